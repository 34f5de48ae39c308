//! Guards for tests and benchmarks that open DDS participants.

/// Network interfaces of this network namespace (names under `/sys/class/net`).
pub fn interfaces() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir("/sys/class/net")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Panics unless `lo` is the only network interface, i.e. we run inside
/// `unshare -n sh -c 'ip link set lo up && ...'`, so no DDS traffic can leave the machine.
pub fn assert_private_netns() {
    let ifs = interfaces();
    assert!(
        ifs == ["lo"],
        "refusing to open a DDS participant: network interfaces are {ifs:?}, expected only [\"lo\"]. \
         Run inside a private network namespace: unshare -n sh -c 'ip link set lo up && <command>'"
    );
}
