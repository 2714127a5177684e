//! # wec-model: the device model of the heaving floater
//!
//! One definition of the physics that the plant (`wec-plant`), the filters (`wec-filters`)
//! and the controllers (`wec-control`) share, built from the typed parameters of `wec-config`:
//!
//! - [`physics`]: the heave equation of motion and each force law (hydrostatic and PTO spring,
//!   the radiation state space, Morison drag, Coulomb-Stribeck and smooth friction), with the
//!   state indices [`physics::Z`], [`physics::V`], [`physics::QR`];
//! - [`hydro`]: the floater's frequency-domain hydrodynamic table (`config/hydro/`): excitation
//!   coefficient, added mass and radiation damping against frequency;
//! - [`pto`]: the active power take-off: the converter's current loop and force limit, the
//!   generator's copper loss, the end stops of the stroke;
//! - [`power`]: what limits the absorbed power: the complex-conjugate limit of a sea and the
//!   power of a passive damper, from the hydrodynamic table.
//!
//! The equations, their units and the corrections of the paper's misprints are in
//! `docs/model.md` sections 2, 3 and 9.

pub mod hydro;
pub mod physics;
pub mod power;
pub mod pto;

pub use hydro::HydroTable;
pub use physics::{DragLaw, FrictionLaw, HeaveModel, HeaveState};
pub use pto::{ConverterLaw, CopperLoss, EndStopLaw};
