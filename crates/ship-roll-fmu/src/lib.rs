//! `libship_roll.so`: the FMI 2.0 entry points of the ship roll model
//! ([`slosh_ship_roll::fmu::Instance`]), packaged as `binaries/linux64/ship_roll.so`.

slosh_fmi2::export_fmi2!(slosh_ship_roll::fmu::Instance);
