//! The bridge's binary as a deployment starts it: a mistyped ROS 2 configuration is refused before
//! it joins the bus, naming the file and the field. (Its place here also has cargo build the binary
//! with the rest of the tests, for the end-to-end ROS 2 tests that start it.)

use std::process::Command;

#[test]
fn a_mistyped_ros2_config_is_refused_with_its_file_and_field() {
    let dir = std::env::temp_dir().join(format!("hrc-ros2-bin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("ros2.toml");
    std::fs::write(&file, "domian = 3\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hrc-ros2"))
        .arg("--ros2-config")
        .arg(&file)
        .args(["--mode", "peer", "--cfg", "listen/endpoints:[]"])
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("ros2.toml") && stderr.contains("domian"),
        "{stderr}"
    );
}
