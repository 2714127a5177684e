//! # wec-model: the device model of the heaving floater
//!
//! One definition of the physics that the plant (`wec-plant`) and the filters (`wec-filters`)
//! share, built from the typed parameters of `wec-config`:
//!
//! - [`physics`]: the heave equation of motion and each force law (hydrostatic and PTO spring,
//!   the radiation state space, Morison drag, Coulomb-Stribeck and smooth friction), with the
//!   state indices [`physics::Z`], [`physics::V`], [`physics::QR`];
//! - [`hydro`]: the floater's frequency-domain hydrodynamic table (`config/hydro/`): excitation
//!   coefficient, added mass and radiation damping against frequency.
//!
//! The equations, their units and the corrections of the paper's misprints are in
//! `docs/model.md` sections 2 and 3.

pub mod hydro;
pub mod physics;

pub use hydro::HydroTable;
pub use physics::{DragLaw, FrictionLaw, HeaveModel, HeaveState};
