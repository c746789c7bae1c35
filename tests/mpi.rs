//! Several ranks under `mpirun` (built with `--features mpi`; `.ci/run`
//! installs OpenMPI and runs these with 2 ranks).
use std::process::Command;

/// `mpirun -n RANKS wgsph ARGS…` with OpenMPI's root and oversubscription
/// switches (CI runs as root on two cores).
fn mpirun(ranks: usize, args: &[&str]) -> std::process::Output {
    let xdg = std::env::temp_dir().join("wgsph-mpi-xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    Command::new("mpirun")
        .args(["-n", &ranks.to_string(), env!("CARGO_BIN_EXE_wgsph")])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .env("XDG_RUNTIME_DIR", &xdg)
        .output()
        .expect("mpirun not found: install OpenMPI (`bash .ci/install-deps`)")
}

#[test]
fn two_ranks_see_each_other_and_a_gpu_each() {
    let out = mpirun(2, &["ranks"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    for r in 0..2 {
        assert!(stdout.contains(&format!("rank {r} of 2 (local rank {r}): ")), "{stdout}");
    }
    assert_eq!(stdout.matches("2 rank(s) ok").count(), 1, "{stdout}");
    assert!(stdout.contains("Open MPI") || stdout.contains("MPICH"), "{stdout}");
}

/// With a case, rank 0 prints how it splits over the launch's ranks.
#[test]
fn two_ranks_plan_a_case() {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/dam_break_lobovsky_2d.toml");
    let out = mpirun(2, &["ranks", "--case", case, "--set", "dx=0.02"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("over 2 rank(s): slices of cell layers along axis x"), "{stdout}");
    assert!(stdout.contains("rank 0: layers 0..") && stdout.contains("rank 1: layers "), "{stdout}");
}
