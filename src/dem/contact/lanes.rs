//! Lanes of `f64`: the contact law of the batched kernel and its candidate test are written once,
//! generic over `Lanes`. `f64` is one lane (the scalar form, compiled for any processor);
//! `F64x4` is four lanes in AVX2 registers (x86_64). Every operation is the IEEE operation lane by
//! lane (no fused multiply-add), and the branches of the law are selects, so every form gives the
//! same bits for every number.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A group of `N` lanes of `f64` with the kernel's operations.
///
/// `Isa` is a proof, a value of which exists only where the processor runs these lanes; every
/// constructor of a group takes one, so that the operations on a group may be safe.
pub trait Lanes: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> {
    type Isa: Copy;
    /// One flag per lane.
    type Mask: Copy;
    /// One `u32` per lane (particle and pair indices).
    type Index: Copy;
    const N: usize;

    fn splat(isa: Self::Isa, x: f64) -> Self;
    /// # Safety
    /// `p..p + N` are readable `f64`s.
    unsafe fn load(isa: Self::Isa, p: *const f64) -> Self;
    /// # Safety
    /// `p..p + N` are writable `f64`s.
    unsafe fn store(self, p: *mut f64);
    fn sqrt(self) -> Self;
    /// The sign bit cleared.
    fn abs(self) -> Self;
    /// `self < o` (false for NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// `self > o` (false for NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// `self != o` (true for NaN).
    fn ne(self, o: Self) -> Self::Mask;
    /// `!(self >= o)` (true for NaN).
    fn not_ge(self, o: Self) -> Self::Mask;
    /// `if self < o { self } else { o }`.
    fn min(self, o: Self) -> Self;
    /// `if m { a } else { b }`, lane by lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// `if m { a } else { +0.0 }`, lane by lane.
    fn and(m: Self::Mask, a: Self) -> Self;
    /// `if m { +0.0 } else { a }`, lane by lane.
    fn and_not(m: Self::Mask, a: Self) -> Self;
    fn mask_and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// False only if no lane of `m` is set: the lanes may skip work that only set lanes need. The
    /// scalar lane answers true, so that its loops stay free of branches (and vectorise).
    fn may_any(m: Self::Mask) -> bool;
    /// Bit q set where lane q of `m` is set.
    fn bits(m: Self::Mask) -> usize;

    /// # Safety
    /// `p..p + N` are readable `u32`s.
    unsafe fn load_index(isa: Self::Isa, p: *const u32) -> Self::Index;
    /// The `u32`s `p..p + N` (the other places 0).
    ///
    /// # Safety
    /// `p..p + N` are readable `u32`s.
    unsafe fn read_indices(p: *const u32) -> [u32; 4];
    /// Lane q from `f(q)`.
    fn from_fn(isa: Self::Isa, f: impl Fn(usize) -> f64) -> Self;
    /// The 3-vectors `p[i[q]]` as (x, y, z) lanes.
    ///
    /// # Safety
    /// `p` points to an array of 3-vectors of `f64` of which every `i[q]` is an element.
    unsafe fn gather3(isa: Self::Isa, p: *const f64, i: [u32; 4]) -> [Self; 3];
    /// The lanes set in `bits` stored packed to the front of `p..p + N`, in order (the places after
    /// them get unspecified values of the group).
    ///
    /// # Safety
    /// `p..p + N` are writable `f64`s.
    unsafe fn store_packed(self, bits: usize, p: *mut f64);
    /// As `store_packed`, for indices.
    ///
    /// # Safety
    /// `p..p + N` are writable `u32`s.
    unsafe fn store_index_packed(isa: Self::Isa, i: Self::Index, bits: usize, p: *mut u32);
    /// The indices `k, k + 1, ..`.
    fn index_sequence(isa: Self::Isa, k: u32) -> Self::Index;
}

/// The proof for the scalar lane: every processor runs it.
#[derive(Clone, Copy, Debug)]
pub struct Scalar;

impl Lanes for f64 {
    type Isa = Scalar;
    type Mask = bool;
    type Index = u32;
    const N: usize = 1;

    #[inline(always)]
    fn splat(_: Scalar, x: f64) -> f64 {
        x
    }
    #[inline(always)]
    unsafe fn load(_: Scalar, p: *const f64) -> f64 {
        // SAFETY: the caller's contract.
        unsafe { *p }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        // SAFETY: the caller's contract.
        unsafe { *p = self }
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn lt(self, o: f64) -> bool {
        self < o
    }
    #[inline(always)]
    fn gt(self, o: f64) -> bool {
        self > o
    }
    #[inline(always)]
    fn ne(self, o: f64) -> bool {
        self != o
    }
    #[inline(always)]
    #[allow(clippy::neg_cmp_op_on_partial_ord, reason = "true for NaN, as the vector compare")]
    fn not_ge(self, o: f64) -> bool {
        !(self >= o)
    }
    #[inline(always)]
    fn min(self, o: f64) -> f64 {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline(always)]
    fn select(m: bool, a: f64, b: f64) -> f64 {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn and(m: bool, a: f64) -> f64 {
        if m {
            a
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn and_not(m: bool, a: f64) -> f64 {
        if m {
            0.0
        } else {
            a
        }
    }
    #[inline(always)]
    fn mask_and(a: bool, b: bool) -> bool {
        a & b
    }
    #[inline(always)]
    fn may_any(_: bool) -> bool {
        true
    }
    #[inline(always)]
    fn bits(m: bool) -> usize {
        m as usize
    }
    #[inline(always)]
    unsafe fn load_index(_: Scalar, p: *const u32) -> u32 {
        // SAFETY: the caller's contract.
        unsafe { *p }
    }
    #[inline(always)]
    unsafe fn read_indices(p: *const u32) -> [u32; 4] {
        // SAFETY: the caller's contract.
        [unsafe { *p }, 0, 0, 0]
    }
    #[inline(always)]
    fn from_fn(_: Scalar, f: impl Fn(usize) -> f64) -> f64 {
        f(0)
    }
    #[inline(always)]
    unsafe fn gather3(_: Scalar, p: *const f64, i: [u32; 4]) -> [f64; 3] {
        // SAFETY: the caller's contract: element i[0] of the array of 3-vectors.
        unsafe {
            let q = p.add(3 * i[0] as usize);
            [*q, *q.add(1), *q.add(2)]
        }
    }
    #[inline(always)]
    unsafe fn store_packed(self, _: usize, p: *mut f64) {
        // SAFETY: the caller's contract.
        unsafe { *p = self }
    }
    #[inline(always)]
    unsafe fn store_index_packed(_: Scalar, i: u32, _: usize, p: *mut u32) {
        // SAFETY: the caller's contract.
        unsafe { *p = i }
    }
    #[inline(always)]
    fn index_sequence(_: Scalar, k: u32) -> u32 {
        k
    }
}

// 3-vectors of lanes, component by component in the order of nalgebra's operations.

#[inline(always)]
pub fn add3<L: Lanes>(a: [L; 3], b: [L; 3]) -> [L; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
pub fn sub3<L: Lanes>(a: [L; 3], b: [L; 3]) -> [L; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
pub fn scale3<L: Lanes>(a: [L; 3], s: L) -> [L; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// (a0 b0 + a1 b1) + a2 b2, as nalgebra's `dot` for 3-vectors.
#[inline(always)]
pub fn dot3<L: Lanes>(a: [L; 3], b: [L; 3]) -> L {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// As nalgebra's `cross`.
#[inline(always)]
pub fn cross3<L: Lanes>(a: [L; 3], b: [L; 3]) -> [L; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx2, F64x4};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Lanes;
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    /// The proof that the processor has AVX2.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx2(());

    impl Avx2 {
        pub fn detect() -> Option<Avx2> {
            std::is_x86_feature_detected!("avx2").then_some(Avx2(()))
        }

        /// # Safety
        /// The processor has AVX2.
        #[inline(always)]
        pub unsafe fn new_unchecked() -> Avx2 {
            Avx2(())
        }
    }

    /// Four lanes in an AVX2 register. A value exists only where the processor has AVX2: every
    /// constructor takes an `Avx2`.
    #[derive(Clone, Copy, Debug)]
    pub struct F64x4(__m256d);

    /// Four lane flags (all bits set or clear per lane).
    #[derive(Clone, Copy, Debug)]
    pub struct Mask4(__m256d);

    /// The operations below call AVX2 intrinsics; an operand `F64x4` or `Mask4` proves that the
    /// processor has AVX2 (see `F64x4`).
    macro_rules! binary {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for F64x4 {
                type Output = F64x4;
                #[inline(always)]
                fn $f(self, o: F64x4) -> F64x4 {
                    // SAFETY: an F64x4 exists only where the processor has AVX2.
                    F64x4(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    binary!(Add, add, _mm256_add_pd);
    binary!(Sub, sub, _mm256_sub_pd);
    binary!(Mul, mul, _mm256_mul_pd);
    binary!(Div, div, _mm256_div_pd);

    impl Neg for F64x4 {
        type Output = F64x4;
        /// The sign bit flipped, as `-x` for an `f64`.
        #[inline(always)]
        fn neg(self) -> F64x4 {
            // SAFETY: an F64x4 exists only where the processor has AVX2.
            F64x4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    /// For each 4-bit mask, its set lanes first, in order, as 32-bit lane indices of a vector of
    /// four 64-bit lanes (`.0`) and of four 32-bit lanes (`.1`); the other places repeat lane 0.
    const fn tables() -> ([[i32; 8]; 16], [[i32; 4]; 16]) {
        let (mut w64, mut w32) = ([[0i32; 8]; 16], [[0i32; 4]; 16]);
        let mut m = 0;
        while m < 16 {
            let (mut q, mut p) = (0usize, 0usize);
            while q < 4 {
                if (m >> q) & 1 == 1 {
                    w64[m][2 * p] = 2 * q as i32;
                    w64[m][2 * p + 1] = 2 * q as i32 + 1;
                    w32[m][p] = q as i32;
                    p += 1;
                }
                q += 1;
            }
            m += 1;
        }
        (w64, w32)
    }
    const TABLES: ([[i32; 8]; 16], [[i32; 4]; 16]) = tables();

    // Every `unsafe` block of this impl: an `F64x4`, a `Mask4` or an `Avx2` operand proves that the
    // processor has AVX2; pointer contracts are the callers' (see the trait).
    impl Lanes for F64x4 {
        type Isa = Avx2;
        type Mask = Mask4;
        type Index = __m128i;
        const N: usize = 4;

        #[inline(always)]
        fn splat(_: Avx2, x: f64) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        unsafe fn load(_: Avx2, p: *const f64) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_loadu_pd(p) })
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f64) {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe { _mm256_storeu_pd(p, self.0) }
        }
        #[inline(always)]
        fn sqrt(self) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn abs(self) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        fn lt(self, o: F64x4) -> Mask4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            Mask4(unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn gt(self, o: F64x4) -> Mask4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            Mask4(unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn ne(self, o: F64x4) -> Mask4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            Mask4(unsafe { _mm256_cmp_pd::<_CMP_NEQ_UQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn not_ge(self, o: F64x4) -> Mask4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            Mask4(unsafe { _mm256_cmp_pd::<_CMP_NGE_UQ>(self.0, o.0) })
        }
        /// `_mm256_min_pd(a, b)` is `a < b ? a : b`.
        #[inline(always)]
        fn min(self, o: F64x4) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_min_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: Mask4, a: F64x4, b: F64x4) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_blendv_pd(b.0, a.0, m.0) })
        }
        #[inline(always)]
        fn and(m: Mask4, a: F64x4) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_and_pd(m.0, a.0) })
        }
        #[inline(always)]
        fn and_not(m: Mask4, a: F64x4) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_andnot_pd(m.0, a.0) })
        }
        #[inline(always)]
        fn mask_and(a: Mask4, b: Mask4) -> Mask4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            Mask4(unsafe { _mm256_and_pd(a.0, b.0) })
        }
        #[inline(always)]
        fn may_any(m: Mask4) -> bool {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe { _mm256_movemask_pd(m.0) != 0 }
        }
        #[inline(always)]
        fn bits(m: Mask4) -> usize {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe { _mm256_movemask_pd(m.0) as usize }
        }
        #[inline(always)]
        unsafe fn load_index(_: Avx2, p: *const u32) -> __m128i {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe { _mm_loadu_si128(p as *const __m128i) }
        }
        #[inline(always)]
        unsafe fn read_indices(p: *const u32) -> [u32; 4] {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe { [*p, *p.add(1), *p.add(2), *p.add(3)] }
        }
        #[inline(always)]
        fn from_fn(_: Avx2, f: impl Fn(usize) -> f64) -> F64x4 {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            F64x4(unsafe { _mm256_setr_pd(f(0), f(1), f(2), f(3)) })
        }
        /// Each element's (x, y) and z loaded, then shuffled (no gather instruction: loads and
        /// shuffles are faster, and nothing past an element is read).
        #[inline(always)]
        unsafe fn gather3(_: Avx2, p: *const f64, i: [u32; 4]) -> [F64x4; 3] {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe {
                let at = |q: usize| p.add(3 * i[q] as usize);
                let a = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(at(0))), _mm_loadu_pd(at(2))); // x0 y0 x2 y2
                let b = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(at(1))), _mm_loadu_pd(at(3))); // x1 y1 x3 y3
                let z01 = _mm_loadh_pd(_mm_load_sd(at(0).add(2)), at(1).add(2));
                let z23 = _mm_loadh_pd(_mm_load_sd(at(2).add(2)), at(3).add(2));
                [
                    F64x4(_mm256_unpacklo_pd(a, b)),
                    F64x4(_mm256_unpackhi_pd(a, b)),
                    F64x4(_mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(z01), z23)),
                ]
            }
        }
        #[inline(always)]
        unsafe fn store_packed(self, bits: usize, p: *mut f64) {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe {
                let idx = _mm256_loadu_si256(TABLES.0[bits & 15].as_ptr() as *const __m256i);
                _mm256_storeu_pd(p, _mm256_castsi256_pd(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(self.0), idx)))
            }
        }
        #[inline(always)]
        unsafe fn store_index_packed(_: Avx2, i: __m128i, bits: usize, p: *mut u32) {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe {
                let idx = _mm_loadu_si128(TABLES.1[bits & 15].as_ptr() as *const __m128i);
                _mm_storeu_si128(p as *mut __m128i, _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(i), idx)))
            }
        }
        #[inline(always)]
        fn index_sequence(_: Avx2, k: u32) -> __m128i {
            // SAFETY: AVX2, proven by an operand; pointers as the trait's contract.
            unsafe { _mm_add_epi32(_mm_set1_epi32(k as i32), _mm_setr_epi32(0, 1, 2, 3)) }
        }
    }
}
