//! The independent DDS peer written against Debian's Fast DDS 2.9 (`tests/fastdds/secure_peer.cpp`):
//! [`secure_peer`] builds it with g++ on first use and returns the executable's path.
//!
//! Needs `apt-get install g++ libfastrtps-dev` (Fast DDS 2.9.1, built with DDS Security).
//! Run it like every DDS process of the tests: inside the test's private network namespace.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::SystemTime;

/// The compile line (the same as in the source's first lines), without the source and `-o`.
const GXX: &str = "g++";
const FLAGS: &[&str] = &["-std=c++17", "-O1"];
const LIBS: &[&str] = &["-lfastrtps", "-lfastcdr"];

/// `target/fastdds/secure_peer`, built from `tests/fastdds/secure_peer.cpp` when it is missing
/// or older than the source. Safe when several tests or test binaries ask at once: each compiles
/// to a name of its own and renames it into place. Panics with g++'s messages if the build fails.
pub fn secure_peer() -> PathBuf {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(build).clone()
}

fn modified(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

fn build() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("tests/fastdds/secure_peer.cpp");
    let dir = root.join("target/fastdds");
    let bin = dir.join("secure_peer");
    let src_time = modified(&src).unwrap_or_else(|| panic!("{} is missing", src.display()));
    if modified(&bin).is_some_and(|t| t >= src_time) {
        return bin;
    }
    std::fs::create_dir_all(&dir)
        .unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
    // One build per process (the OnceLock), so the process id names the temporary uniquely.
    let tmp = dir.join(format!(".secure_peer.{}.tmp", std::process::id()));
    let out = Command::new(GXX)
        .args(FLAGS)
        .arg(&src)
        .arg("-o")
        .arg(&tmp)
        .args(LIBS)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run {GXX} to build the Fast DDS peer ({e}): apt-get install g++ libfastrtps-dev")
        });
    if !out.status.success() {
        let _ = std::fs::remove_file(&tmp);
        panic!(
            "building the Fast DDS peer failed ({GXX} {} {} -o {} {}: {}):\n{}\n\
             hint: it needs Debian's Fast DDS 2.9 headers and libraries: apt-get install libfastrtps-dev",
            FLAGS.join(" "),
            src.display(),
            bin.display(),
            LIBS.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim_end()
        );
    }
    std::fs::rename(&tmp, &bin).unwrap_or_else(|e| {
        let _ = std::fs::remove_file(&tmp);
        panic!("cannot move the built peer to {}: {e}", bin.display())
    });
    bin
}
