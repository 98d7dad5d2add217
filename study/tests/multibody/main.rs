//! Bodies and joints (MULTIBODY.md) with the constrained explicit step
//! (RATTLE): the reference problems that need only it, against their
//! closed-form values, and the bad input the joints bring. One test binary,
//! a module a topic; the scenario text the tests share is in [`fixtures`].

#[path = "../../../tests/common/mod.rs"]
mod common;
mod fixtures;

mod bad_input;
mod modal;
mod plate_points;
mod plates;
mod resume;
mod rigid;
mod statics;
