//! Arrays refilled at a list rebuild by the two threads of a team, each thread writing the
//! part that its own kick and force pass read next (performance issue).
//!
//! Why: a cache line last written by one core has to be fetched from that core by the other.
//! When the calling thread alone re-ordered the particles and copied the second thread's list
//! rows, the second thread's next passes read almost all of their data out of the first core's
//! cache (its kick took 2.5–5 times the first thread's on equal halves,
//! reports/performance.md). Written in two parts, each part stays with the thread that uses
//! it. The values are the same whoever writes them, so results are unchanged bit for bit.

use super::team::Team;
use std::mem::MaybeUninit;

/// Replaces `v` by `v[order[0]], v[order[1]], ...`, built in `tmp` (which gets the old
/// contents, for reuse); with a team, the entries from the split point on are written by the
/// worker.
pub fn permute<T: Copy + Send + Sync>(
    v: &mut Vec<T>,
    tmp: &mut Vec<T>,
    order: &[u32],
    team: Option<(&Team, usize)>,
) {
    let src = &v[..];
    // SAFETY: a part of `first..first + len` is zipped with `order[first..]`, which is at least
    // as long (the slots are order.len() in all): every slot is written (or `src[o]` panics
    // first, and `fill` then never sets the length)
    unsafe {
        fill(tmp, order.len(), team, |dst, first| {
            for (d, &o) in dst.iter_mut().zip(&order[first..]) {
                d.write(src[o as usize]);
            }
        })
    };
    std::mem::swap(v, tmp);
}

/// Sets `dst` to `f` of each element of `src`; with a team, the entries from the split point
/// on are written by the worker.
pub fn map<S: Sync, T: Send>(
    dst: &mut Vec<T>,
    src: &[S],
    team: Option<(&Team, usize)>,
    f: impl Fn(&S) -> T + Sync,
) {
    // SAFETY: a part of `first..first + len` is zipped with `src[first..]`, which is exactly as
    // long (the slots are src.len() in all): every slot is written
    unsafe {
        fill(dst, src.len(), team, |d, first| {
            for (d, s) in d.iter_mut().zip(&src[first..]) {
                d.write(f(s));
            }
        })
    };
}

/// Sets `v` to `len` elements written by `write(part, first)` (the elements `first..first +
/// part.len()`): once for all of them, or with a team once on each thread, split at the team's
/// split point.
///
/// # Safety
/// `write` must initialise every slot of the part it is given (or panic).
unsafe fn fill<T: Send>(
    v: &mut Vec<T>,
    len: usize,
    team: Option<(&Team, usize)>,
    write: impl Fn(&mut [MaybeUninit<T>], usize) + Sync,
) {
    v.clear();
    v.reserve(len);
    let slots = &mut v.spare_capacity_mut()[..len];
    match team {
        Some((team, m)) if m < len => {
            let (a, b) = slots.split_at_mut(m);
            let write = &write;
            team.join(|| write(a, 0), || write(b, m));
        }
        _ => write(slots, 0),
    }
    // SAFETY: `write` initialised every slot of 0..len (the caller's promise; the two parts
    // cover it), and a panic in it would not have reached here
    unsafe { v.set_len(len) };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_threads_write_the_same_arrays_as_one() {
        let team = Team::new().unwrap();
        let v0: Vec<u64> = (0..1000).map(|k| k * 7 + 3).collect();
        let order: Vec<u32> = (0..997).rev().map(|k| (k * 13 % 1000) as u32).collect();
        let want: Vec<u64> = order.iter().map(|&o| v0[o as usize]).collect();
        for split in [0, 1, 500, 996, 997, 2000] {
            let (mut v, mut tmp) = (v0.clone(), Vec::new());
            permute(&mut v, &mut tmp, &order, Some((&team, split)));
            assert_eq!(v, want, "split {split}");
            assert_eq!(tmp, v0, "the old contents are kept for reuse");
            let mut c = vec![9u64; 3];
            map(&mut c, &want, Some((&team, split)), |x| x + 1);
            assert_eq!(c, want.iter().map(|x| x + 1).collect::<Vec<_>>());
        }
        let (mut v, mut tmp) = (v0.clone(), Vec::new());
        permute(&mut v, &mut tmp, &order, None);
        assert_eq!(v, want);
    }
}
