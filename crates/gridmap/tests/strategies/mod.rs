//! proptest strategies for the grid laws, all bounded: masks of 1-28 × 1-28 cells that mix
//! random noise (density 0-60 %) with outlines of up to five rectangles (rooms, which make
//! holes, islands and rings of walls) and with up to four diagonal runs (staircases, which
//! make pinches and long chords).
#![allow(dead_code)]

use proptest::prelude::*;

/// A mask: (cells, width, height), `cells[j * width + i]`.
pub(crate) type Mask = (Vec<bool>, usize, usize);

pub(crate) fn mask() -> impl Strategy<Value = Mask> {
    (1usize..=28, 1usize..=28, 0.0f64..0.6).prop_flat_map(|(w, h, density)| {
        (
            Just(w),
            Just(h),
            proptest::collection::vec(proptest::bool::weighted(density), w * h),
            proptest::collection::vec((0..w, 0..h, 1..=w, 1..=h, 1usize..=2), 0..=5),
            proptest::collection::vec((0..w, 0..h, 2usize..=20, any::<bool>()), 0..=4),
        )
            .prop_map(|(w, h, noise, rects, diagonals)| {
                let mut cells = noise;
                let mut set = |x: usize, y: usize| {
                    if x < w && y < h {
                        cells[y * w + x] = true;
                    }
                };
                for (x, y, rw, rh, t) in rects {
                    for k in 0..rw {
                        for d in 0..t {
                            set(x + k, y + d);
                            set(x + k, (y + rh).saturating_sub(1 + d));
                        }
                    }
                    for k in 0..rh {
                        for d in 0..t {
                            set(x + d, y + k);
                            set((x + rw).saturating_sub(1 + d), y + k);
                        }
                    }
                }
                for (x, y, len, up) in diagonals {
                    for k in 0..len {
                        let yy = if up { y + k } else { y.wrapping_sub(k) };
                        set(x + k, yy);
                    }
                }
                (cells, w, h)
            })
    })
}

/// A simplification tolerance (cells): none, under one, one, or several.
pub(crate) fn tolerance() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), Just(0.7), Just(1.0), Just(1.5), Just(3.0)]
}
