//! Runtime dispatch to wider vector instructions for the hot image loops.
//!
//! The product is built for the baseline of its target (SSE2 on x86-64), so one binary runs on
//! any companion computer. Most x86-64 machines have AVX2, which doubles the width of the
//! loops the compiler vectorises; [`vectorised!`] compiles a function's body twice, once for
//! the baseline and once with AVX2 enabled, and picks one per call from what the CPU says
//! (`is_x86_feature_detected!`, cached by the standard library). The two are the same Rust
//! code: integer arithmetic gives identical results, and floating point too, since Rust never
//! fuses a multiply and an add on its own. On other targets (aarch64's NEON is its baseline)
//! there is one version.
//!
//! [`portable`] runs a closure with the baseline versions on the calling thread: the tests
//! compare the two, and the benchmarks measure the gain.

use std::cell::Cell;

thread_local! {
    static PORTABLE: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` with every [`vectorised!`] function on this thread taking its baseline version.
pub fn portable<T>(f: impl FnOnce() -> T) -> T {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            PORTABLE.with(|p| p.set(self.0));
        }
    }
    let _restore = Restore(PORTABLE.with(|p| p.replace(true)));
    f()
}

/// Whether this thread may take the AVX2 versions: the CPU has AVX2 and the bit instructions
/// that came with it (POPCNT, BMI1, BMI2, LZCNT: a population count is one instruction, where
/// the baseline needs a dozen), and no [`portable`] call is in progress.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn use_avx2() -> bool {
    use std::arch::is_x86_feature_detected as has;
    has!("avx2")
        && has!("popcnt")
        && has!("bmi1")
        && has!("bmi2")
        && has!("lzcnt")
        && !PORTABLE.with(Cell::get)
}

/// Whether this thread may take the AVX2 versions: never on this target.
#[cfg(not(target_arch = "x86_64"))]
#[inline]
pub fn use_avx2() -> bool {
    false
}

/// Defines a free function whose body is compiled for the baseline and, on x86-64, again with
/// AVX2 (and POPCNT, BMI1, BMI2, LZCNT) enabled; each call takes the AVX2 one where
/// [`use_avx2`] says so. The body is inlined into both, so the helpers it calls should be
/// `#[inline(always)]` to be widened too.
macro_rules! vectorised {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,popcnt,bmi1,bmi2,lzcnt")]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                if $crate::cpu::use_avx2() {
                    // SAFETY: the CPU has these features (`use_avx2` asked it).
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}
pub(crate) use vectorised;

#[cfg(test)]
mod tests {
    use super::*;

    vectorised! {
        fn sum_bytes(values: &[u8]) -> u32 {
            values.iter().map(|&v| u32::from(v)).sum()
        }
    }

    #[test]
    fn both_versions_give_the_same_and_portable_restores_the_choice() {
        let values: Vec<u8> = (0..1000).map(|k| (k * 37 % 251) as u8).collect();
        let before = use_avx2();
        let wide = sum_bytes(&values);
        let narrow = portable(|| {
            assert!(!use_avx2());
            sum_bytes(&values)
        });
        assert_eq!(wide, narrow);
        assert_eq!(wide, values.iter().map(|&v| u32::from(v)).sum::<u32>());
        assert_eq!(use_avx2(), before);
    }
}
