//! rumbo's pilot, thesis sections 2.5-2.6: the trajectory-tracking laws, the one pure step
//! that runs them, a Follow's cycle and the closed loop against a simulated robot. No
//! transport here: the controller service (`rumbo-controller`) puts it on gRPC. The
//! design, equations and misprint corrections are in `docs/pilot.md`.
//!
//! * the laws, each named after its mathematics: [`potential`] (2.22)-(2.29),
//!   [`de_luca`] (2.30)-(2.32), [`open_loop`] (2.21), [`kanayama`] (Kanayama et al. 1990);
//! * [`vocabulary`]: what every law measures, commands and carries, its errors and the
//!   check of a step's inputs, on `rumbo_math::check`'s rules (the laws depend on it);
//! * [`turn`]: in-place turns, the predicate [`turn::is_turn`] and the turn sub-law the
//!   laws share while the reference turns in place (it depends on no other module; the
//!   laws depend on it);
//! * [`law`]: the spec of which law to run and [`law::step`], the dispatch (it depends on
//!   the laws and the vocabulary);
//! * [`reactive`]: the reactive layer, range readings as repulsive potentials (1.36)-(1.40)
//!   summed with a law's command, and the check that a sensed obstacle blocks the way;
//! * [`follow`]: one Follow's cycle, [`follow::Tracker`], clocked by the service;
//! * [`closed_loop`]: a law against rumbo-robot's simulator (the thesis's E1 and E2).

pub mod closed_loop;
pub mod de_luca;
pub mod follow;
pub mod kanayama;
pub mod law;
pub mod open_loop;
pub mod potential;
pub mod reactive;
pub mod turn;
pub mod vocabulary;
