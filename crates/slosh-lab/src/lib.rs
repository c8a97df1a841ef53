//! slosh-lab: the measurements behind the README's figures. The speed-accuracy study
//! (`slosh study`), the stress runs (`slosh stress`), the dam-break benchmark (`slosh bench`),
//! signal measures (periods, smoothing), plots and a plain-thread run scheduler.

pub mod alloc;
pub mod bench;
pub mod roofline;
pub mod signal;
pub mod stress;
pub mod study;
pub mod workers;
