//! A pass the device rejects must stop the run at its next read-back, not
//! leave it to go on from (and write out) what the pass did not do.
use wgsph::gpu::{Gpu, Kernel};
use wgsph::particles::CountUniform;
use wgsph::Dim;

#[test]
fn a_rejected_pass_fails_the_next_read_back() {
    // Its own device: the error stays with it, not with the shared one.
    let gpu = Gpu::new().expect("a GPU adapter (or the software Vulkan driver)");
    let copy = Kernel::new(&gpu, "copy", "main", Dim::Two, 64, &[]).unwrap();
    let data: Vec<u32> = (0..256).collect();
    let src = gpu.storage_init("src", &data).unwrap();
    let dst = gpu.storage("dst", 1024).unwrap();
    let count = gpu.params("count", &CountUniform::new(64));
    let mut enc = gpu.encoder("good copy");
    copy.run(&gpu, &mut enc, &[("count_in", &count), ("src", &src), ("dst", &dst)], 64);
    gpu.submit(enc);
    assert_eq!(gpu.read::<u32>(&dst, 256).unwrap(), data, "a valid pass reads back");
    // One buffer short of the kernel's bindings: the device rejects it.
    let mut enc = gpu.encoder("bad copy");
    copy.run(&gpu, &mut enc, &[("count_in", &count), ("src", &src)], 64);
    gpu.submit(enc);
    let err = gpu.read::<u32>(&dst, 256).expect_err("a read-back after a rejected pass must fail");
    assert!(err.to_string().contains("rejected a pass"), "{err}");
}
