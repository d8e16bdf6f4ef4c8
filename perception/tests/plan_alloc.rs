//! What `planner.rs` claims (issue 16): its buffers are reused, so once they have grown to the
//! largest overlay and path so far, a replan — a new overlay and a plan — allocates nothing. A
//! counting global allocator counts the allocations of this thread while the overlay alternates
//! between two obstacle sets that each force a re-inflation and a new path.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failed unwrap is a failed test

mod plan_common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use plan_common::*;
use shared_types::{Pose2, Stamp};

struct Counting;
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_replan_with_a_changed_overlay_allocates_nothing_once_the_buffers_have_grown() {
    // A 6 m × 4 m room at 5 cm; two different boxes on the straight line from start to goal.
    let g = grid(120, 80, 0.05, &[]);
    let w = g.width;
    let block = |x0: usize, y0: usize| -> Vec<usize> { (y0..y0 + 6).flat_map(|y| (x0..x0 + 6).map(move |x| y * w + x)).collect() };
    let (first, second) = (block(40, 37), block(80, 37));
    let mut planner = planner(&g, 0.3);
    let mut out = empty_path();
    let (start, goal) = (Pose2::new(0.5, 2.0, 0.0), Pose2::new(5.5, 2.0, 0.0));
    let mut plan_id = 0;
    let mut replan = |planner: &mut perception::plan::Planner, cells: &[usize], out: &mut shared_types::channels::TimedPath| {
        plan_id += 1;
        planner.set_overlay(cells);
        planner.plan(start, goal, plan_id, Stamp::ZERO, out).unwrap();
        out.plan_id
    };
    // Warm-up: every buffer grows to what these two overlays need.
    for _ in 0..3 {
        replan(&mut planner, &first, &mut out);
        replan(&mut planner, &second, &mut out);
    }
    let last_warm_path = out.points[..out.len as usize].to_vec();
    ALLOCATIONS.store(0, Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let mut ids = [0; 6];
    for (k, id) in ids.iter_mut().enumerate() {
        *id = replan(&mut planner, if k % 2 == 0 { &first } else { &second }, &mut out);
    }
    COUNTING.with(|c| c.set(false));
    let allocations = ALLOCATIONS.load(Ordering::SeqCst);
    // The replans were real: new ids, and the last path (second box) is the warm-up's last.
    assert_eq!(ids, [7, 8, 9, 10, 11, 12]);
    assert_eq!(out.points[..out.len as usize], last_warm_path[..]);
    assert_eq!(allocations, 0, "{allocations} allocations in 6 replans after warm-up");
}
