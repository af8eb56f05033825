//! Where the parallel tasks run: on the calling thread, or on a pool of worker threads owned by
//! the world. The pool's threads are joined when the world is dropped, so none outlives the FMU
//! instance (a master may unload the library right after fmi2FreeInstance); no process-global pool,
//! so instances stay independent. Tasks are handed out dynamically (each thread takes the next task
//! index from a shared counter, so a thread that finishes early takes more) and their results come
//! back in task order: since every task writes its own disjoint data and results are combined in
//! task order, results do not depend on the number of threads or on which thread ran what.
//!
//! Between jobs a worker spins briefly on the job counter before it sleeps on a condition variable,
//! and the caller spins briefly for the workers to finish before it sleeps: a time step runs a few
//! jobs of some tens of microseconds each, for which a sleep and a wake-up per job would cost about
//! as much as the job. The spins are short and yield the processor; a pool with more threads than
//! the process has cores does not spin at all.

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

/// The lifetime-erased job the workers run: call with (task index).
type Job = *const (dyn Fn(usize) + Sync);

struct State {
    job: Option<(Job, usize)>,
    shutdown: bool,
}

// SAFETY: the job pointer is only dereferenced while `Pool::run`, which owns the job, waits for
// the workers (see there); the rest of the state is plain data.
unsafe impl Send for State {}

struct Shared {
    state: Mutex<State>,
    /// The job's number; a new value publishes a new job (set under `state`'s lock).
    generation: AtomicU64,
    /// The next task index to hand out.
    next: AtomicUsize,
    /// Workers still on the current job.
    running: AtomicUsize,
    panicked: AtomicBool,
    /// Spin before sleeping: only when every thread of the pool can have a core of its own (else a
    /// spinning thread takes the core that the thread it waits for needs).
    spin: bool,
    work: Condvar,
    done: Condvar,
}

/// Busy-wait rounds (of `SPIN` pause instructions, then a yield) before a thread sleeps.
const SPIN_ROUNDS: usize = 64;
const SPIN: usize = 64;

/// Wait until `ready()` holds, spinning (and yielding) for a while if `spin`; false if it did not
/// in that time.
fn spin_until(spin: bool, ready: impl Fn() -> bool) -> bool {
    if !spin {
        return ready();
    }
    for _ in 0..SPIN_ROUNDS {
        for _ in 0..SPIN {
            if ready() {
                return true;
            }
            std::hint::spin_loop();
        }
        std::thread::yield_now();
    }
    ready()
}

pub struct Pool {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
}

impl Pool {
    /// `threads` in all: the caller and threads - 1 workers.
    fn new(threads: usize) -> std::io::Result<Pool> {
        let shared = Arc::new(Shared {
            state: Mutex::new(State { job: None, shutdown: false }),
            generation: AtomicU64::new(0),
            next: AtomicUsize::new(0),
            running: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            spin: threads <= std::thread::available_parallelism().map(|c| c.get()).unwrap_or(1),
            work: Condvar::new(),
            done: Condvar::new(),
        });
        let mut handles = Vec::new();
        for w in 1..threads {
            let sh = shared.clone();
            match std::thread::Builder::new().name(format!("dem-worker-{w}")).spawn(move || worker(sh)) {
                Ok(h) => handles.push(h),
                Err(e) => {
                    // Join the workers started so far (dropping the pool shuts them down).
                    drop(Pool { shared, handles });
                    return Err(e);
                }
            }
        }
        Ok(Pool { shared, handles })
    }

    fn threads(&self) -> usize {
        self.handles.len() + 1
    }

    /// Run `f(t)` for every t in 0..ntasks, on the caller and the workers, each taking the next
    /// task index as it becomes free.
    fn run(&self, ntasks: usize, f: &(dyn Fn(usize) + Sync)) {
        let sh = &*self.shared;
        // SAFETY: the job pointer is only used by the workers until `running` drops to zero, which
        // this function waits for before returning, so `f` outlives every use.
        let job: Job = unsafe { std::mem::transmute::<*const (dyn Fn(usize) + Sync + '_), Job>(f as *const _) };
        {
            let mut st = sh.state.lock().unwrap_or_else(|e| e.into_inner());
            st.job = Some((job, ntasks));
            sh.next.store(0, Ordering::Relaxed);
            sh.panicked.store(false, Ordering::Relaxed);
            sh.running.store(self.handles.len(), Ordering::Relaxed);
            sh.generation.fetch_add(1, Ordering::Release);
        }
        sh.work.notify_all();
        let mine = catch_unwind(AssertUnwindSafe(|| take_tasks(sh, ntasks, f)));
        if !spin_until(sh.spin, || sh.running.load(Ordering::Acquire) == 0) {
            let mut st = sh.state.lock().unwrap_or_else(|e| e.into_inner());
            while sh.running.load(Ordering::Acquire) > 0 {
                st = sh.done.wait(st).unwrap_or_else(|e| e.into_inner());
            }
        }
        sh.state.lock().unwrap_or_else(|e| e.into_inner()).job = None;
        if let Err(p) = mine {
            std::panic::resume_unwind(p);
        }
        if sh.panicked.load(Ordering::Acquire) {
            panic!("a DEM worker thread panicked");
        }
    }
}

/// Run tasks of the current job until none is left.
fn take_tasks(sh: &Shared, ntasks: usize, f: &(dyn Fn(usize) + Sync)) {
    loop {
        let t = sh.next.fetch_add(1, Ordering::Relaxed);
        if t >= ntasks {
            return;
        }
        f(t);
    }
}

fn worker(sh: Arc<Shared>) {
    let mut seen = 0u64;
    loop {
        spin_until(sh.spin, || sh.generation.load(Ordering::Acquire) != seen);
        let (job, ntasks) = {
            let mut st = sh.state.lock().unwrap_or_else(|e| e.into_inner());
            loop {
                if st.shutdown {
                    return;
                }
                let g = sh.generation.load(Ordering::Acquire);
                if g != seen {
                    seen = g;
                    if let Some(j) = st.job {
                        break j;
                    }
                }
                st = sh.work.wait(st).unwrap_or_else(|e| e.into_inner());
            }
        };
        // SAFETY: see Pool::run: the job stays valid until this worker reports done.
        let f = unsafe { &*job };
        if catch_unwind(AssertUnwindSafe(|| take_tasks(&sh, ntasks, f))).is_err() {
            sh.panicked.store(true, Ordering::Release);
        }
        if sh.running.fetch_sub(1, Ordering::AcqRel) == 1 {
            // The last one: wake the caller if it sleeps (under the lock, so that it cannot be
            // between its check and its wait).
            let _st = sh.state.lock().unwrap_or_else(|e| e.into_inner());
            sh.done.notify_all();
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        {
            let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
            st.shutdown = true;
            self.shared.generation.fetch_add(1, Ordering::Release);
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
