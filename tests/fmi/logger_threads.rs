//! Loggers and threads: eight instances stepping at the same time in eight threads, each with its
//! own C logger (componentEnvironment = its own capture), each receive exactly their own messages:
//! every record names their instance, and every message that carries a thread's mark is there,
//! once, in that thread's capture only.

use std::sync::{Arc, Barrier};

use crate::support::*;
use dem_step_monitor::variables::vr;

const THREADS: usize = 8;
const ROUNDS: usize = 40;

/// A value reference no variable has, unique to thread `k` and round `i`.
fn mark(k: usize, i: usize) -> u32 {
    1_000_000 + (k * 1000 + i) as u32
}

#[test]
fn eight_instances_in_eight_threads_each_receive_only_their_own_messages() {
    let barrier = Arc::new(Barrier::new(THREADS));
    let handles: Vec<_> = (0..THREADS)
        .map(|k| {
            let barrier = barrier.clone();
            std::thread::spawn(move || {
                let name = format!("logger-thread-{k}");
                // All categories on: events and every call are logged too.
                let f = Fmu::with_logging(&name, true);
                assert_eq!(f.set_string(vr::SCENE, SMALL_SCENE), OK);
                // A tiny fraction_r makes every step a warning with the monitor's numbers.
                assert_eq!(f.set_real(vr::FRACTION_R, 1e-9), OK);
                f.init(0.0);
                barrier.wait();
                for i in 0..ROUNDS {
                    assert_eq!(f.set_real(mark(k, i), 1.0), ERROR);
                    let t = i as f64 * 1e-4;
                    assert_eq!(f.step(t, (i + 1) as f64 * 1e-4 - t), WARNING);
                }
                (name, f.log.records())
            })
        })
        .collect();
    let results: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    for (k, (name, records)) in results.iter().enumerate() {
        assert!(records.iter().all(|r| &r.instance == name), "thread {k} received another instance's messages");
        let errors: Vec<_> = records.iter().filter(|r| r.status == ERROR).collect();
        assert_eq!(errors.len(), ROUNDS, "thread {k}: {} error messages", errors.len());
        for i in 0..ROUNDS {
            let own = format!("unknown value reference {}:", mark(k, i));
            assert_eq!(records.iter().filter(|r| r.message.contains(&own)).count(), 1, "thread {k}: {own}");
        }
        for j in (0..THREADS).filter(|&j| j != k) {
            for i in 0..ROUNDS {
                let other = format!("unknown value reference {}:", mark(j, i));
                assert!(!records.iter().any(|r| r.message.contains(&other)), "thread {k} received thread {j}'s message");
            }
        }
        // Warnings (one per step at least) and the call log reached the right logger too.
        assert!(records.iter().filter(|r| r.status == WARNING).count() >= ROUNDS, "thread {k}");
        assert!(records.iter().any(|r| r.category == "logFmiCalls" && r.message.starts_with("fmi2DoStep(")), "thread {k}");
        assert!(records.iter().any(|r| r.category == "logEvents"), "thread {k}");
    }
}
