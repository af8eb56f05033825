//! Where the slab tasks run: on the calling thread, or on a small pool of worker threads owned by
//! the world. The pool's threads are joined when the world is dropped, so none outlives the FMU
//! instance (a master may unload the library right after fmi2FreeInstance); no process-global pool,
//! so instances stay independent. Tasks are assigned statically (task t to thread t mod n) and
//! results come back in task order; since every task writes its own disjoint data and sums are
//! combined in task order, results do not depend on the number of threads.

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

/// The lifetime-erased job the workers run: call with (task index).
type Job = *const (dyn Fn(usize) + Sync);

struct State {
    generation: u64,
    job: Option<(Job, usize)>,
    /// Workers still running the current job.
    running: usize,
    panicked: bool,
    shutdown: bool,
}

// SAFETY: the job pointer is only dereferenced while `Pool::run`, which owns the job, waits for
// the workers (see there); the rest of the state is plain data.
unsafe impl Send for State {}

struct Shared {
    state: Mutex<State>,
    work: Condvar,
    done: Condvar,
}

pub struct Pool {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
}

impl Pool {
    /// `threads` in all: the caller and threads - 1 workers.
    fn new(threads: usize) -> std::io::Result<Pool> {
        let shared = Arc::new(Shared {
            state: Mutex::new(State { generation: 0, job: None, running: 0, panicked: false, shutdown: false }),
            work: Condvar::new(),
            done: Condvar::new(),
        });
        let mut handles = Vec::new();
        for w in 1..threads {
            let sh = shared.clone();
            let h = std::thread::Builder::new().name(format!("dem-worker-{w}")).spawn(move || worker(sh, w, threads))?;
            handles.push(h);
        }
        Ok(Pool { shared, handles })
    }

    fn threads(&self) -> usize {
        self.handles.len() + 1
    }

    /// Run `f(t)` for every t in 0..ntasks: thread k runs the tasks t with t mod threads == k.
    fn run(&self, ntasks: usize, f: &(dyn Fn(usize) + Sync)) {
        let n = self.threads();
        // SAFETY: the job pointer is only used by the workers until `running` drops to zero, which
        // this function waits for before returning, so `f` outlives every use.
        let job: Job = unsafe { std::mem::transmute::<*const (dyn Fn(usize) + Sync + '_), Job>(f as *const _) };
        {
            let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
            st.job = Some((job, ntasks));
            st.running = n - 1;
            st.panicked = false;
            st.generation += 1;
        }
        self.shared.work.notify_all();
        let mine = catch_unwind(AssertUnwindSafe(|| {
            let mut t = 0;
            while t < ntasks {
                f(t);
                t += n;
            }
        }));
        let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
        while st.running > 0 {
            st = self.shared.done.wait(st).unwrap_or_else(|e| e.into_inner());
        }
        st.job = None;
        let worker_panicked = st.panicked;
        drop(st);
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if worker_panicked {
            panic!("a DEM worker thread panicked");
        }
    }
}

fn worker(sh: Arc<Shared>, index: usize, threads: usize) {
    let mut seen = 0u64;
    loop {
        let (job, ntasks) = {
            let mut st = sh.state.lock().unwrap_or_else(|e| e.into_inner());
            loop {
                if st.shutdown {
                    return;
                }
                if st.generation != seen {
                    if let Some(j) = st.job {
                        seen = st.generation;
                        break j;
                    }
                }
                st = sh.work.wait(st).unwrap_or_else(|e| e.into_inner());
            }
        };
        // SAFETY: see Pool::run: the job stays valid until this worker reports done.
        let f = unsafe { &*job };
        let result = catch_unwind(AssertUnwindSafe(|| {
            let mut t = index;
            while t < ntasks {
                f(t);
                t += threads;
            }
        }));
        let mut st = sh.state.lock().unwrap_or_else(|e| e.into_inner());
        if result.is_err() {
            st.panicked = true;
        }
        st.running -= 1;
        if st.running == 0 {
            sh.done.notify_all();
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        {
            let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
            st.shutdown = true;
        }
        self.shared.work.notify_all();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

/// The executor of a world.
#[derive(Default)]
pub enum Exec {
    #[default]
    Serial,
    Threads(Pool),
}

/// One result slot per task, each written by exactly one thread.
struct Slots<R>(Vec<UnsafeCell<Option<R>>>);
// SAFETY: each slot is written by exactly one thread (`put`'s contract) and read only after every
// writer has finished; the values sent between threads are `Send`.
unsafe impl<R: Send> Sync for Slots<R> {}

impl<R> Slots<R> {
    /// # Safety
    /// Slot k is written by one thread only, and read after all writers have finished.
    unsafe fn put(&self, k: usize, r: R) {
        // SAFETY: the caller's contract: no other access to slot k meanwhile.
        unsafe { *self.0[k].get() = Some(r) };
    }
}

impl Exec {
    /// An executor with `threads` threads in all (1 or less: serial; serial too if threads cannot
    /// be started).
    pub fn with_threads(threads: usize) -> Exec {
        if threads <= 1 {
            return Exec::Serial;
        }
        match Pool::new(threads) {
            Ok(p) => Exec::Threads(p),
            Err(_) => Exec::Serial,
        }
    }

    pub fn threads(&self) -> usize {
        match self {
            Exec::Serial => 1,
            Exec::Threads(p) => p.threads(),
        }
    }

    /// Run `f` on every task; results in task order.
    pub fn run<R: Send>(&self, tasks: &[usize], f: &(dyn Fn(usize) -> R + Sync)) -> Vec<R> {
        match self {
            Exec::Threads(pool) if tasks.len() > 1 => {
                let slots = Slots((0..tasks.len()).map(|_| UnsafeCell::new(None)).collect());
                pool.run(tasks.len(), &|k| {
                    let r = f(tasks[k]);
                    // SAFETY: slot k is written by the one thread that runs task k.
                    unsafe { slots.put(k, r) };
                });
                slots.0.into_iter().map(|c| c.into_inner().expect("every task ran")).collect()
            }
            _ => tasks.iter().map(|&s| f(s)).collect(),
        }
    }
}

/// A copy of a world gets its own pool of the same size.
impl Clone for Exec {
    fn clone(&self) -> Exec {
        Exec::with_threads(self.threads())
    }
}

impl std::fmt::Debug for Exec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Exec({} threads)", self.threads())
    }
}

/// The executor is not simulation state: two worlds compare equal whatever they run on.
impl PartialEq for Exec {
    fn eq(&self, _: &Exec) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_in_task_order_on_any_thread_count() {
        let tasks: Vec<usize> = (0..37).collect();
        let serial = Exec::Serial.run(&tasks, &|t| t * t);
        for n in [2, 3] {
            let e = Exec::with_threads(n);
            assert_eq!(e.threads(), n);
            for _ in 0..50 {
                assert_eq!(e.run(&tasks, &|t| t * t), serial);
            }
        }
    }

    #[test]
    fn worker_panic_reaches_the_caller_and_the_pool_survives() {
        let e = Exec::with_threads(2);
        let tasks: Vec<usize> = (0..4).collect();
        let r = catch_unwind(AssertUnwindSafe(|| e.run(&tasks, &|t| if t == 1 { panic!("boom") } else { t })));
        assert!(r.is_err());
        assert_eq!(e.run(&tasks, &|t| t + 1), vec![1, 2, 3, 4]);
    }

    /// Every worker holds the pool's shared state until its thread ends: after the executor is
    /// dropped, no worker may hold it any more.
    #[test]
    fn dropping_joins_the_workers() {
        let e = Exec::with_threads(3);
        let shared = match &e {
            Exec::Threads(pool) => Arc::downgrade(&pool.shared),
            Exec::Serial => panic!("three threads were asked for"),
        };
        // The pool and its two workers.
        assert_eq!(shared.strong_count(), 3);
        let tasks: Vec<usize> = (0..8).collect();
        assert_eq!(e.run(&tasks, &|t| t), tasks);
        drop(e);
        assert_eq!(shared.strong_count(), 0, "a worker thread outlives the executor");
    }
}
