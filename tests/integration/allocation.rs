//! The step loop allocates nothing: every buffer is made before time 0.

use crate::support::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io;
use stockflow::eval::lower::{Fixed, lower};
use stockflow::output::Sink;
use stockflow::sim::{RunSettings, Simulation};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; the counter is a thread-local cell.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as for alloc.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

/// A sink that keeps nothing, so that it allocates nothing either.
struct Checksum(f64);

impl Sink for Checksum {
    fn begin(&mut self, _: &[String]) -> io::Result<()> {
        Ok(())
    }
    fn row(&mut self, time: f64, values: &[f64]) -> io::Result<()> {
        self.0 += time + values.iter().sum::<f64>();
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[test]
fn the_step_loop_does_not_allocate() {
    let listing = std::fs::read_to_string(root().join("models/ship_autopilot.lst")).unwrap();
    let session = session(&listing);
    for method in ["euler", "rk2", "rk4", "rk45", "ros2", "ros23"] {
        let settings = RunSettings {
            method: stockflow::model::Method::parse(method).unwrap(),
            ..session.settings(&Default::default()).unwrap()
        };
        let fixed = Fixed {
            start: settings.start,
            stop: settings.stop,
            dt: settings.dt,
        };
        let lowered = lower(&session.model, fixed, &[]).unwrap();
        let slots: Vec<u32> = lowered.layout.var_slot.clone();
        let columns = vec![String::new(); slots.len()];
        let mut sim = Simulation::new(&lowered, &settings, slots, columns).unwrap();
        let mut sink = Checksum(0.0);
        let before = ALLOCATIONS.with(Cell::get);
        sim.run(&mut sink).unwrap();
        let during = ALLOCATIONS.with(Cell::get) - before;
        assert_eq!(during, 0, "{method}: {during} allocations in 20000 steps");
        assert!(sink.0.is_finite() && sink.0 != 0.0);
    }
}
