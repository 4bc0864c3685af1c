//! Stepping allocates nothing: every buffer is sized at construction and reused.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use skillgraph_sim::{Env, SimConfig};

struct Counting;

thread_local! {
    // Per thread, so the test harness's own threads do not count.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn reset_and_step_do_not_allocate() {
    let cases = [
        ("flocking", vec![0.0, 6.0], vec![1.0, 0.0, 0.4, 3.0]),
        ("flocking", vec![1.0, 6.0], vec![1.0, 0.0, 0.4, 3.0]),
        ("adversarial", vec![1.0, 6.0], vec![1.0, 0.0, 1.0, 3.0, 0.3]),
        ("adversarial", vec![0.0, 4.0], vec![1.0, 0.0, 5.0, 3.0, 0.4]),
    ];
    for (family, env, task) in cases {
        let cfg = SimConfig::from_features(&env, family, &task).unwrap();
        let mut e = Env::new(cfg).unwrap();
        let actions: Vec<f32> = (0..e.n_agents() * 2)
            .map(|k| ((k * 7919) % 200) as f32 / 100.0 - 1.0)
            .collect();
        let before = allocations();
        let mut deaths = 0;
        for seed in 0..3 {
            e.reset(seed);
            for _ in 0..200 {
                e.step(&actions);
                deaths += e.died().iter().filter(|&&d| d).count();
            }
        }
        let during = allocations() - before;
        assert_eq!(
            during, 0,
            "{family} {env:?}: {during} allocations while stepping"
        );
        if family == "adversarial" {
            assert!(deaths > 0, "the adversarial runs include deaths");
        }
    }
}
