//! Slot loads and stores with the bounds checked once per call rather than at every access.
//!
//! The step loop is a few thousand loads a step, and a bounds check is a compare and a branch
//! each: on the paper's model they were an eighth of the instructions (docs/performance.md).
//! A `Reach` is one past the highest slot a piece of code touches; checking the slot vector
//! against it once makes every access below it safe, which is what the unsafe blocks here and
//! at their callers rely on. This module is the only place that skips a check.

use std::marker::PhantomData;

/// One past the highest slot some code reads or writes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Reach(usize);

impl Reach {
    /// The reach of code that touches `slots`.
    pub fn of(slots: impl IntoIterator<Item = usize>) -> Reach {
        let past = |s: usize| s.checked_add(1).expect("a slot index below usize::MAX");
        Reach(slots.into_iter().map(past).max().unwrap_or(0))
    }

    pub fn join(self, other: Reach) -> Reach {
        Reach(self.0.max(other.0))
    }

    /// `values`, checked to hold every slot below the reach.
    #[inline(always)]
    pub fn check(self, values: &[f64]) -> Checked<'_> {
        if values.len() < self.0 {
            too_short(self.0, values.len());
        }
        Checked::new(values)
    }

    /// As `check`, for code that also writes slots.
    #[inline(always)]
    pub fn check_mut(self, values: &mut [f64]) -> CheckedMut<'_> {
        if values.len() < self.0 {
            too_short(self.0, values.len());
        }
        CheckedMut(values)
    }
}

/// Only a program run on a slot vector of another program gets here.
#[cold]
#[inline(never)]
fn too_short(reach: usize, len: usize) -> ! {
    panic!(
        "slot vector of {len} slots for code that reaches slot {}",
        reach - 1
    )
}

/// A slot vector checked against a reach: its start alone, so that a closure gets it in one
/// register (the length is kept in debug builds, for the loads' assertions).
#[derive(Clone, Copy)]
pub struct Checked<'a> {
    start: *const f64,
    #[cfg(debug_assertions)]
    len: usize,
    slots: PhantomData<&'a [f64]>,
}

impl<'a> Checked<'a> {
    /// Only for a vector that `Reach::check` or `CheckedMut::checked` vouches for.
    #[inline(always)]
    fn new(values: &'a [f64]) -> Self {
        Checked {
            start: values.as_ptr(),
            #[cfg(debug_assertions)]
            len: values.len(),
            slots: PhantomData,
        }
    }

    /// The value of `slot`.
    ///
    /// # Safety
    /// `slot` is below the reach this vector was checked against.
    #[inline(always)]
    pub unsafe fn load(self, slot: usize) -> f64 {
        #[cfg(debug_assertions)]
        debug_assert!(slot < self.len);
        // SAFETY: the caller's slot is below the reach, which `Reach::check` compared with
        // the length; the vector is borrowed for `'a`.
        unsafe { *self.start.add(slot) }
    }
}

/// A mutable slot vector checked against a reach.
pub struct CheckedMut<'a>(&'a mut [f64]);

impl CheckedMut<'_> {
    /// # Safety
    /// `slot` is below the reach this vector was checked against.
    #[inline(always)]
    pub unsafe fn load(&self, slot: usize) -> f64 {
        debug_assert!(slot < self.0.len());
        // SAFETY: as for `Checked::load`.
        unsafe { *self.0.get_unchecked(slot) }
    }

    /// # Safety
    /// `slot` is below the reach this vector was checked against.
    #[inline(always)]
    pub unsafe fn store(&mut self, slot: usize, value: f64) {
        debug_assert!(slot < self.0.len());
        // SAFETY: as for `Checked::load`.
        unsafe { *self.0.get_unchecked_mut(slot) = value }
    }

    /// The vector for reading, checked against the same reach.
    #[inline(always)]
    pub fn checked(&self) -> Checked<'_> {
        Checked::new(self.0)
    }

    /// The vector as one pointer that both loads and stores, checked against the same reach.
    #[inline(always)]
    pub fn writable(&mut self) -> Writable<'_> {
        Writable {
            start: self.0.as_mut_ptr(),
            #[cfg(debug_assertions)]
            len: self.0.len(),
            slots: PhantomData,
        }
    }
}

/// A mutable slot vector checked against a reach, as a copyable pointer: what a chain of
/// equations passes from one to the next (`eval::chain`), each reading through it and
/// storing its own value.
#[derive(Clone, Copy)]
pub struct Writable<'a> {
    start: *mut f64,
    #[cfg(debug_assertions)]
    len: usize,
    slots: PhantomData<&'a mut [f64]>,
}

impl<'a> Writable<'a> {
    /// The vector for reading, checked against the same reach.
    #[inline(always)]
    pub fn checked(self) -> Checked<'a> {
        Checked {
            start: self.start,
            #[cfg(debug_assertions)]
            len: self.len,
            slots: PhantomData,
        }
    }

    /// # Safety
    /// `slot` is below the reach this vector was checked against, and no `Checked` made
    /// from it is in use by a caller that assumes the slot unchanged.
    #[inline(always)]
    pub unsafe fn store(self, slot: usize, value: f64) {
        #[cfg(debug_assertions)]
        debug_assert!(slot < self.len);
        // SAFETY: as for `Checked::load`; the pointer came from the vector's `&mut`.
        unsafe { *self.start.add(slot) = value }
    }
}

#[cfg(test)]
mod tests {
    use super::Reach;

    #[test]
    fn reach_is_one_past_the_highest_slot() {
        assert_eq!(Reach::of([3, 7, 2]), Reach::of([6]).join(Reach::of([7])));
        assert_eq!(Reach::of([]), Reach::default());
        let values = [1.0, 2.0, 3.0];
        // SAFETY: slot 2 is below the reach of [2].
        assert_eq!(unsafe { Reach::of([2]).check(&values).load(2) }, 3.0);
    }

    #[test]
    #[should_panic(expected = "slot vector of 3 slots for code that reaches slot 3")]
    fn a_short_vector_is_refused_before_any_load() {
        Reach::of([3]).check(&[0.0; 3]);
    }
}
