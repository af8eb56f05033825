//! The raw writes of a colour's tasks: forces, torques and histories through pointers shared by
//! the tasks, each task writing elements no other task of the colour touches (module docs of
//! `forces`).

use crate::math::Vec3;

/// A raw pointer that may be shared between the tasks of one colour: they write disjoint elements.
#[derive(Clone, Copy)]
pub(crate) struct SharedMut<T>(pub(crate) *mut T);
// SAFETY: the pointer is only dereferenced by tasks that write disjoint elements (module docs).
unsafe impl<T> Send for SharedMut<T> {}
// SAFETY: as for Send.
unsafe impl<T> Sync for SharedMut<T> {}

/// `*p += a`.
///
/// # Safety
/// `p` points to a live element that no other thread accesses meanwhile.
#[inline(always)]
pub(super) unsafe fn add_to(p: *mut Vec3, a: [f64; 3]) {
    // SAFETY: the caller's contract.
    let q = unsafe { &mut *p };
    q.x += a[0];
    q.y += a[1];
    q.z += a[2];
}

/// `*p -= a`.
///
/// # Safety
/// As `add_to`.
#[inline(always)]
pub(super) unsafe fn sub_from(p: *mut Vec3, a: [f64; 3]) {
    // SAFETY: the caller's contract.
    let q = unsafe { &mut *p };
    q.x -= a[0];
    q.y -= a[1];
    q.z -= a[2];
}

// The force and the torque of a particle updated together: both loads before either store. The
// force and torque arrays are large allocations that may start at the same offset within a page,
// and a load that follows a store to the same address modulo 4 KiB is held up by it ("4K
// aliasing"): force store, then torque load of the same particle, is that case.

/// `*pa -= a; *pb += b`, loads first (see above).
///
/// # Safety
/// As `add_to`, for both elements.
#[inline(always)]
pub(super) unsafe fn sub_add(pa: *mut Vec3, a: [f64; 3], pb: *mut Vec3, b: [f64; 3]) {
    // SAFETY: the caller's contract.
    unsafe {
        let (qa, qb) = (*pa, *pb);
        *pa = Vec3::new(qa.x - a[0], qa.y - a[1], qa.z - a[2]);
        *pb = Vec3::new(qb.x + b[0], qb.y + b[1], qb.z + b[2]);
    }
}

/// `*pa += a; *pb += b`, loads first (see above).
///
/// # Safety
/// As `add_to`, for both elements.
#[inline(always)]
pub(super) unsafe fn add_add(pa: *mut Vec3, a: [f64; 3], pb: *mut Vec3, b: [f64; 3]) {
    // SAFETY: the caller's contract.
    unsafe {
        let (qa, qb) = (*pa, *pb);
        *pa = Vec3::new(qa.x + a[0], qa.y + a[1], qa.z + a[2]);
        *pb = Vec3::new(qb.x + b[0], qb.y + b[1], qb.z + b[2]);
    }
}
