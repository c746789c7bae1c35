/// Spatial dimension; one kernel source serves both (see `gpu::shaders`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dim {
    Two,
    Three,
}

impl Dim {
    pub fn n(self) -> usize {
        match self {
            Dim::Two => 2,
            Dim::Three => 3,
        }
    }

    /// 32-bit words of one `vecd` element in a storage array (vec3 pads to 16 bytes).
    pub fn vec_words(self) -> u32 {
        match self {
            Dim::Two => 2,
            Dim::Three => 4,
        }
    }

    pub fn from_n(n: usize) -> Option<Self> {
        match n {
            2 => Some(Dim::Two),
            3 => Some(Dim::Three),
            _ => None,
        }
    }
}
