// Cargo applies a package's [build-dependencies] (the host-side feature pins of Cargo.toml) only
// when the package has a build script.
fn main() {}
