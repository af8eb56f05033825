//! The raw writes of the slab tasks: forces, torques and histories through pointers shared by the
//! tasks, each task writing elements no other task touches meanwhile, and the log of the
//! contributions that wait for the second phase (module docs of `forces`).

use super::Ctx;
use crate::math::Vec3;

/// A contribution logged for the second phase: add `f` to particle i's force and (with rotation)
/// `t` to its torque. A subtraction is logged as the addition of the negated value, which IEEE 754
/// defines to give the same result.
#[derive(Clone, Copy, Debug)]
pub(super) struct Logged {
    pub i: u32,
    pub f: [f64; 3],
    pub t: [f64; 3],
}

/// A slab task's log, and the driven wall's normal forces it met (in wall-pair order), which the
/// pass sums in slab order.
#[derive(Default)]
pub(super) struct Sink {
    pub log: Vec<Logged>,
    pub driven: Vec<f64>,
}

#[inline(always)]
fn neg3(a: [f64; 3]) -> [f64; 3] {
    [-a[0], -a[1], -a[2]]
}

/// Particle p's own sum `fi` (and torque `ti`): added, or logged if p is deferred (`DEFER`: the
/// pass has several slabs; without it nothing is deferred and this is the plain addition).
///
/// # Safety
/// p < n belongs to the calling task's slab.
#[inline(always)]
pub(super) unsafe fn owner<const TANGENTIAL: bool, const DEFER: bool>(c: &Ctx, sink: &mut Sink, p: usize, fi: [f64; 3], ti: [f64; 3]) {
    if DEFER && c.defers(p) {
        sink.log.push(Logged { i: p as u32, f: fi, t: ti });
    } else {
        // SAFETY: the caller's contract; p is not deferred, so no other task writes it.
        unsafe {
            if TANGENTIAL {
                add_add(c.f.0.add(p), fi, c.torque.0.add(p), ti);
            } else {
                add_to(c.f.0.add(p), fi);
            }
        }
    }
}

/// Partner j's share of a contact: the force `force` subtracted and (with rotation) `tor_j` added,
/// or both logged if j is deferred.
///
/// # Safety
/// j < n is a partner of a pair of the calling task's slab.
#[inline(always)]
pub(super) unsafe fn partner<const TANGENTIAL: bool, const DEFER: bool>(
    c: &Ctx,
    sink: &mut Sink,
    j: usize,
    force: [f64; 3],
    tor_j: [f64; 3],
) {
    if DEFER && c.defers(j) {
        sink.log.push(Logged { i: j as u32, f: neg3(force), t: tor_j });
    } else {
        // SAFETY: the caller's contract; a partner that is not deferred belongs to the task's slab.
        unsafe {
            if TANGENTIAL {
                sub_add(c.f.0.add(j), force, c.torque.0.add(j), tor_j);
            } else {
                sub_from(c.f.0.add(j), force);
            }
        }
    }
}

/// Add a logged contribution.
///
/// # Safety
/// e.i < n, and no other thread accesses particle e.i meanwhile.
#[inline(always)]
pub(super) unsafe fn apply<const TANGENTIAL: bool>(c: &Ctx, e: &Logged) {
    let i = e.i as usize;
    // SAFETY: the caller's contract.
    unsafe {
        if TANGENTIAL {
            add_add(c.f.0.add(i), e.f, c.torque.0.add(i), e.t);
        } else {
            add_to(c.f.0.add(i), e.f);
        }
    }
}

/// A raw pointer that may be shared between the tasks of one phase: they write disjoint elements.
#[derive(Clone, Copy)]
pub(crate) struct SharedMut<T>(pub(crate) *mut T);
// SAFETY: the pointer is only dereferenced by tasks that write disjoint elements (module docs).
unsafe impl<T> Send for SharedMut<T> {}
// SAFETY: as for Send.
unsafe impl<T> Sync for SharedMut<T> {}

impl<T> SharedMut<T> {
    /// The pointer (a closure that calls this captures the whole `SharedMut`, which is `Sync`,
    /// rather than its field).
    pub(crate) fn ptr(&self) -> *mut T {
        self.0
    }
}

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
