//! Link flags of the cdylib (the C ABI and the FMU binary).
fn main() {
    // FMU hosts (fmpy) unload the library when an instance is freed; the solver's worker
    // threads may still be winding down then. `nodelete` keeps the code mapped, so a worker
    // finishing after the unload does not jump into unmapped memory.
    println!("cargo:rustc-cdylib-link-arg=-Wl,-z,nodelete");
    println!("cargo:rerun-if-changed=build.rs");
}
