//! Convex decomposition of a simple polygon: ear-clipping triangulation (O(n²), exact
//! orientation) followed by Hertel–Mehlhorn merging (at most 4× the minimum number of parts),
//! so that a non-convex obstacle grows as 𝒫 ⊕ (−ℛ) = ⋃ᵢ (𝒫ᵢ ⊕ (−ℛ)) (thesis section 2.7,
//! Algorithm 3 needs convex input). Adjacent parts share diagonals exactly, which the
//! visibility test relies on. Details and degenerate cases: docs/geometry.md, "Convex
//! decomposition".

use crate::cancel::Cancel;
use crate::config_space::GeometryError;
use crate::polygon::Polygon;
use crate::predicates::orient_sign;
use rumbo_math::Point2;

/// Cuts a simple polygon into convex polygons whose union is `polygon` and whose interiors
/// are disjoint. Returns `[polygon.clone()]` when it is already convex.
pub fn convex_decomposition(polygon: &Polygon) -> Vec<Polygon> {
    convex_parts(polygon, &Cancel::never()).expect("never cancelled")
}

/// [`convex_decomposition`], stopping with [`GeometryError::Cancelled`] once `cancel` is
/// set (checked at every ear and every diagonal, each O(n)).
pub(crate) fn convex_parts(
    polygon: &Polygon,
    cancel: &Cancel,
) -> Result<Vec<Polygon>, GeometryError> {
    if polygon.is_convex() {
        return Ok(vec![polygon.clone()]);
    }
    let v = polygon.vertices();
    let triangles = ear_clip_until(v, cancel)?;
    Ok(hertel_mehlhorn(v, triangles, cancel)?
        .into_iter()
        .map(|cycle| {
            Polygon::from_ccw_unchecked(strip_straight(
                &cycle.iter().map(|&i| v[i]).collect::<Vec<_>>(),
            ))
        })
        .collect())
}

/// Ear-clipping triangulation of a simple counter-clockwise polygon; triangles as
/// counter-clockwise vertex-index triples.
pub fn ear_clip(v: &[Point2]) -> Vec<[usize; 3]> {
    ear_clip_until(v, &Cancel::never()).expect("never cancelled")
}

/// [`ear_clip`], checking `cancel` before each ear test.
fn ear_clip_until(v: &[Point2], cancel: &Cancel) -> Result<Vec<[usize; 3]>, GeometryError> {
    let n = v.len();
    let mut next: Vec<usize> = (0..n).map(|i| (i + 1) % n).collect();
    let mut prev: Vec<usize> = (0..n).map(|i| (i + n - 1) % n).collect();
    let mut remaining = n;
    let mut tris = Vec::with_capacity(n.saturating_sub(2));
    let mut i = 0;
    let mut since_last = 0;
    while remaining > 3 {
        cancel.check()?;
        let (a, b, c) = (prev[i], i, next[i]);
        let turn = orient_sign(v[a], v[b], v[c]);
        let is_ear = turn > 0 && {
            let mut k = next[c];
            let mut clear = true;
            while k != a {
                // Only reflex or straight vertices can lie inside an ear's triangle.
                let reflex = orient_sign(v[prev[k]], v[k], v[next[k]]) <= 0;
                if reflex
                    && orient_sign(v[a], v[b], v[k]) >= 0
                    && orient_sign(v[b], v[c], v[k]) >= 0
                    && orient_sign(v[c], v[a], v[k]) >= 0
                {
                    clear = false;
                    break;
                }
                k = next[k];
            }
            clear
        };
        // A straight-through vertex (turn 0) left by earlier clipping is dropped as a
        // zero-area triangle once no proper ear is available.
        if is_ear || (turn == 0 && since_last > remaining) {
            if is_ear {
                tris.push([a, b, c]);
            }
            next[a] = c;
            prev[c] = a;
            remaining -= 1;
            since_last = 0;
            i = a;
        } else {
            i = next[i];
            since_last += 1;
            assert!(
                since_last <= 2 * remaining + 2,
                "ear clipping found no ear: the polygon is not simple"
            );
        }
    }
    let (a, b, c) = (prev[i], i, next[i]);
    if orient_sign(v[a], v[b], v[c]) > 0 {
        tris.push([a, b, c]);
    }
    Ok(tris)
}

/// Hertel–Mehlhorn: greedily removes inessential diagonals of a triangulation.
fn hertel_mehlhorn(
    v: &[Point2],
    triangles: Vec<[usize; 3]>,
    cancel: &Cancel,
) -> Result<Vec<Vec<usize>>, GeometryError> {
    let n = v.len();
    let mut parts: Vec<Option<Vec<usize>>> = triangles.iter().map(|t| Some(t.to_vec())).collect();
    // Diagonals: triangle edges that are not polygon edges, each once (a < b).
    let mut diagonals = Vec::new();
    for t in &triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let boundary = (a + 1) % n == b || (b + 1) % n == a;
            if !boundary && a < b {
                diagonals.push((a, b));
            }
        }
    }
    let find = |parts: &[Option<Vec<usize>>], a: usize, b: usize| -> Option<(usize, usize)> {
        for (pi, p) in parts.iter().enumerate() {
            if let Some(c) = p {
                for k in 0..c.len() {
                    if c[k] == a && c[(k + 1) % c.len()] == b {
                        return Some((pi, k));
                    }
                }
            }
        }
        None
    };
    for (a, b) in diagonals {
        cancel.check()?;
        let (Some((p1, k1)), Some((p2, k2))) = (find(&parts, a, b), find(&parts, b, a)) else {
            continue;
        };
        let c1 = parts[p1].as_ref().expect("live part");
        let c2 = parts[p2].as_ref().expect("live part");
        // c1 = [.., a, b, ..], c2 = [.., b, a, ..]. Merged: b .. (around c1) .. a, then
        // a .. (around c2) .. b, without repeating a and b.
        let mut merged = Vec::with_capacity(c1.len() + c2.len() - 2);
        let m1 = c1.len();
        for s in 0..m1 {
            merged.push(c1[(k1 + 1 + s) % m1]); // starts at b, ends at a
        }
        let m2 = c2.len();
        for s in 2..m2 {
            merged.push(c2[(k2 + s) % m2]); // after a, up to before b
        }
        let convex_at = |cycle: &[usize], x: usize| {
            let m = cycle.len();
            let k = cycle
                .iter()
                .position(|&y| y == x)
                .expect("vertex of merged part");
            orient_sign(
                v[cycle[(k + m - 1) % m]],
                v[cycle[k]],
                v[cycle[(k + 1) % m]],
            ) >= 0
        };
        if convex_at(&merged, a) && convex_at(&merged, b) {
            parts[p1] = Some(merged);
            parts[p2] = None;
        }
    }
    Ok(parts.into_iter().flatten().collect())
}

/// Removes vertices where the boundary runs straight on (exact).
pub(crate) fn strip_straight(c: &[Point2]) -> Vec<Point2> {
    let mut out: Vec<Point2> = c.to_vec();
    let mut changed = true;
    while changed && out.len() > 3 {
        changed = false;
        let m = out.len();
        for k in 0..m {
            if orient_sign(out[(k + m - 1) % m], out[k], out[(k + 1) % m]) == 0 {
                out.remove(k);
                changed = true;
                break;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn poly(v: &[(f64, f64)]) -> Polygon {
        Polygon::new_validated(v.iter().map(|&(x, y)| Point2::new(x, y)).collect()).unwrap()
    }

    fn check(p: &Polygon, max_parts: usize) -> Vec<Polygon> {
        let parts = convex_decomposition(p);
        assert!(parts.len() <= max_parts, "{} parts", parts.len());
        let total: f64 = parts.iter().map(Polygon::area).sum();
        assert_relative_eq!(total, p.area(), max_relative = 1e-12);
        for q in &parts {
            assert!(q.is_convex(), "{q:?}");
            assert!(q.area() > 0.0);
        }
        parts
    }

    #[test]
    fn convex_polygon_is_its_own_decomposition() {
        let sq = poly(&[(0., 0.), (1., 0.), (1., 1.), (0., 1.)]);
        assert_eq!(check(&sq, 1), vec![sq]);
    }

    #[test]
    fn l_shape_gives_two_parts() {
        let l = poly(&[(0., 0.), (2., 0.), (2., 1.), (1., 1.), (1., 2.), (0., 2.)]);
        check(&l, 2);
    }

    #[test]
    fn comb_with_collinear_reflex_vertices() {
        // A comb: teeth whose reflex vertices lie exactly on one line (y = 1).
        let comb = poly(&[
            (0., 0.),
            (5., 0.),
            (5., 2.),
            (4., 2.),
            (4., 1.),
            (3., 1.),
            (3., 2.),
            (2., 2.),
            (2., 1.),
            (1., 1.),
            (1., 2.),
            (0., 2.),
        ]);
        check(&comb, 8);
    }

    #[test]
    fn star_with_many_reflex_vertices() {
        let mut v = Vec::new();
        for k in 0..14 {
            let t = k as f64 * std::f64::consts::TAU / 14.0;
            let r = if k % 2 == 0 { 3.0 } else { 1.0 };
            v.push((r * t.cos(), r * t.sin()));
        }
        check(&poly(&v), 14);
    }

    #[test]
    fn a_cancelled_decomposition_stops() {
        // A comb of 200 teeth: hundreds of ears and diagonals.
        let mut v = vec![(0., 0.), (400., 0.)];
        for t in (0..200).rev() {
            let x = 2.0 * t as f64;
            v.extend([(x + 2., 2.), (x + 1., 2.), (x + 1., 1.), (x, 1.)]);
        }
        v.pop();
        v.push((0., 2.));
        let comb = poly(&v);
        let cancel = Cancel::new();
        assert_eq!(convex_parts(&comb, &cancel).unwrap(), check(&comb, 4 * 201));
        cancel.cancel();
        assert_eq!(convex_parts(&comb, &cancel), Err(GeometryError::Cancelled));
    }
}
