//! `rumbo.common.v1` trajectories ⇄ the curve library: the navigator writes them, the pilot
//! reads them back into something it can evaluate exactly at any time.

use rumbo_curve::pieces::{COEFFICIENTS, Poly};
use rumbo_curve::{
    Circle, Curve, CurveError, Epicycle, Line, Motion, Piece, Pieces, PiecewiseCubic, Sample,
    Segment,
};
use rumbo_math::{Point2, Real};
use rumbo_proto::common::v1 as common;

use crate::FieldError;

/// A curve error as a field error, the field prefixed with `prefix` (e.g. `curve.`).
pub fn curve_error(err: &CurveError, prefix: &str) -> FieldError {
    FieldError::new(format!("{prefix}{}", err.field()), err.to_string())
}

fn center(v: Option<&common::Vec2>) -> Point2 {
    v.map(|v| Point2::new(v.x, v.y))
        .unwrap_or_else(|| Point2::new(0.0, 0.0))
}

/// An analytic reference curve on `[0, duration]`; `field` is its request field (`curve`).
pub fn reference_curve(
    curve: Option<&common::ReferenceCurve>,
    duration: Real,
    field: &str,
) -> Result<Box<dyn Curve + Send + Sync>, FieldError> {
    use common::reference_curve::Curve as Kind;
    let kind = curve
        .and_then(|c| c.curve.as_ref())
        .ok_or_else(|| FieldError::new(field, "one of epicycle, circle or line is required"))?;
    let prefix = format!("{field}.");
    let boxed: Box<dyn Curve + Send + Sync> = match kind {
        Kind::Epicycle(e) => {
            let common::Epicycle {
                a1,
                a2,
                w1,
                w2,
                phi1,
                phi2,
                center: c,
            } = e;
            let e = Epicycle {
                a1: *a1,
                a2: *a2,
                w1: *w1,
                w2: *w2,
                phi1: *phi1,
                phi2: *phi2,
                center: center(c.as_ref()),
                duration,
            };
            Box::new(e.validated().map_err(|e| curve_error(&e, &prefix))?)
        }
        Kind::Circle(c) => {
            let common::Circle {
                center: ctr,
                radius,
                angular_rate,
                phase,
            } = c;
            let c = Circle {
                center: center(ctr.as_ref()),
                radius: *radius,
                angular_speed: *angular_rate,
                phase: *phase,
                duration,
            };
            Box::new(c.validated().map_err(|e| curve_error(&e, &prefix))?)
        }
        Kind::Line(l) => {
            let common::Line {
                start,
                heading,
                speed,
            } = l;
            let l = Line {
                start: center(start.as_ref()),
                heading: *heading,
                speed: *speed,
                duration,
            };
            Box::new(l.validated().map_err(|e| curve_error(&e, &prefix))?)
        }
    };
    Ok(boxed)
}

/// Contract segments → the exact piecewise cubic.
pub fn segments(
    segments: &[common::TrajectorySegment],
    field: &str,
) -> Result<PiecewiseCubic, FieldError> {
    let mut out = Vec::with_capacity(segments.len());
    for (i, s) in segments.iter().enumerate() {
        let common::TrajectorySegment { t0, t1, cx, cy } = s;
        let four = |c: &Vec<f64>, name: &str| -> Result<[Real; 4], FieldError> {
            c.as_slice().try_into().map_err(|_| {
                FieldError::new(
                    format!("{field}[{i}].{name}"),
                    format!("needs exactly 4 coefficients, got {}", c.len()),
                )
            })
        };
        out.push(Segment {
            t0: *t0,
            t1: *t1,
            cx: four(cx, "cx")?,
            cy: four(cy, "cy")?,
        });
    }
    PiecewiseCubic::new(out).map_err(|e| curve_error(&e, ""))
}

/// Contract pieces → the exact pieces. A polynomial has 1 to 7 coefficients; a turn's
/// position exactly one each.
pub fn pieces(pieces: &[common::TrajectoryPiece], field: &str) -> Result<Pieces, FieldError> {
    let mut out = Vec::with_capacity(pieces.len());
    for (i, p) in pieces.iter().enumerate() {
        let common::TrajectoryPiece {
            t0,
            t1,
            cx,
            cy,
            ctheta,
        } = p;
        let poly = |c: &Vec<f64>, name: &str, most: usize| -> Result<Poly, FieldError> {
            if c.is_empty() || c.len() > most {
                return Err(FieldError::new(
                    format!("{field}[{i}].{name}"),
                    format!("needs 1 to {most} coefficients, got {}", c.len()),
                ));
            }
            let mut out = [0.0; COEFFICIENTS];
            out[..c.len()].copy_from_slice(c);
            Ok(out)
        };
        let motion = if ctheta.is_empty() {
            Motion::Move {
                cx: poly(cx, "cx", COEFFICIENTS)?,
                cy: poly(cy, "cy", COEFFICIENTS)?,
            }
        } else {
            let (x, y) = (poly(cx, "cx", 1)?, poly(cy, "cy", 1)?);
            Motion::Turn {
                at: Point2::new(x[0], y[0]),
                heading: poly(ctheta, "ctheta", COEFFICIENTS)?,
            }
        };
        out.push(Piece {
            t0: *t0,
            t1: *t1,
            motion,
        });
    }
    Pieces::new(out).map_err(|e| curve_error(&e, ""))
}

/// The exact pieces as the contract's messages, trailing zero coefficients dropped.
pub fn pieces_pb(pieces: &Pieces) -> Vec<common::TrajectoryPiece> {
    let trim = |c: &[Real]| {
        let n = c.iter().rposition(|&v| v != 0.0).map_or(1, |i| i + 1);
        c[..n].to_vec()
    };
    pieces
        .pieces()
        .iter()
        .map(|p| match &p.motion {
            Motion::Move { cx, cy } => common::TrajectoryPiece {
                t0: p.t0,
                t1: p.t1,
                cx: trim(cx),
                cy: trim(cy),
                ctheta: Vec::new(),
            },
            Motion::Turn { at, heading } => common::TrajectoryPiece {
                t0: p.t0,
                t1: p.t1,
                cx: vec![at.x],
                cy: vec![at.y],
                ctheta: trim(heading),
            },
        })
        .collect()
}

/// A sample as the contract's message.
pub fn sample_pb(s: &Sample) -> common::TrajectorySample {
    let Sample {
        t,
        x,
        y,
        theta,
        v,
        omega,
        dx,
        dy,
        ddx,
        ddy,
        dv,
        domega,
    } = *s;
    common::TrajectorySample {
        t,
        x,
        y,
        theta,
        v,
        omega,
        dx,
        dy,
        ddx,
        ddy,
        dv,
        domega,
    }
}

/// A contract sample as the curve library's, every number finite; `field` names it.
pub fn sample(s: &common::TrajectorySample, field: &str) -> Result<Sample, FieldError> {
    let common::TrajectorySample {
        t,
        x,
        y,
        theta,
        v,
        omega,
        dx,
        dy,
        ddx,
        ddy,
        dv,
        domega,
    } = *s;
    let f = |name: &str, value: Real| -> Result<Real, FieldError> {
        Ok(crate::check::finite(&format!("{field}.{name}"), value)?)
    };
    Ok(Sample {
        t: f("t", t)?,
        x: f("x", x)?,
        y: f("y", y)?,
        theta: f("theta", theta)?,
        v: f("v", v)?,
        omega: f("omega", omega)?,
        dx: f("dx", dx)?,
        dy: f("dy", dy)?,
        ddx: f("ddx", ddx)?,
        ddy: f("ddy", ddy)?,
        dv: f("dv", dv)?,
        domega: f("domega", domega)?,
    })
}

/// The exact segments as the contract's messages.
pub fn segments_pb(curve: &PiecewiseCubic) -> Vec<common::TrajectorySegment> {
    curve
        .segments()
        .iter()
        .map(|s| common::TrajectorySegment {
            t0: s.t0,
            t1: s.t1,
            cx: s.cx.to_vec(),
            cy: s.cy.to_vec(),
        })
        .collect()
}

/// A contract trajectory as a curve the pilot can evaluate exactly: its segments, or its
/// analytic curve (over `[0, summary.duration]`). `field` is its request field.
pub fn trajectory_curve(
    t: &common::Trajectory,
    field: &str,
) -> Result<Box<dyn Curve + Send + Sync>, FieldError> {
    let common::Trajectory {
        samples: _,
        segments: segs,
        summary,
        curve,
        pieces: ps,
    } = t;
    if !segs.is_empty() && !ps.is_empty() {
        return Err(FieldError::new(
            field,
            "carries both segments and pieces: one exact form only",
        ));
    }
    if !segs.is_empty() {
        return Ok(Box::new(segments(segs, &format!("{field}.segments"))?));
    }
    if !ps.is_empty() {
        return Ok(Box::new(pieces(ps, &format!("{field}.pieces"))?));
    }
    if curve.is_some() {
        let duration = summary.as_ref().map(|s| s.duration).unwrap_or(0.0);
        return reference_curve(curve.as_ref(), duration, &format!("{field}.curve"));
    }
    Err(FieldError::new(
        field,
        "needs segments, pieces or an analytic curve (with summary.duration)",
    ))
}
