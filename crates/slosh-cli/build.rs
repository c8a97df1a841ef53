fn main() {
    // The C-variadic FMI logger of the in-process hosts (src/host_logger.c).
    cc::Build::new()
        .file("src/host_logger.c")
        .compile("slosh_host_logger");
    println!("cargo:rerun-if-changed=src/host_logger.c");
}
