// A field of a block vector: `stride` unknowns per particle, the field at
// `component` (see `linalg::FieldSplit`).
struct Split {
    n: u32,
    stride: u32,
    component: u32,
    _pad: u32,
}
