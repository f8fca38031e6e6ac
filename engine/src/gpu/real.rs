//! The shader real on the host: f32 or f64, and `Pod` for host twins generic over it.

use attmc_shaders::Precision;
use bytemuck::Pod;

/// A shader real on the host: f32 or f64.
pub trait Real: Pod + Copy + Default + std::fmt::Debug + PartialEq {
    /// From f64 (rounded to nearest for f32).
    fn from_f64(v: f64) -> Self;
    /// To f64 (exact).
    fn to_f64(self) -> f64;
    /// The matching shader precision.
    const PRECISION: Precision;
}

impl Real for f32 {
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    const PRECISION: Precision = Precision::F32;
}

impl Real for f64 {
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    const PRECISION: Precision = Precision::F64;
}

/// `Pod` for host twins generic over the shader real. Only for `#[repr(C)]` structs whose fields
/// are all `R` (f32 or f64), arrays of it, or other such structs: no padding, every bit pattern
/// valid (bytemuck's derive cannot see through the generic).
macro_rules! real_pod {
    ($($t:ident),* $(,)?) => {$(
        // SAFETY: see the macro's contract above; checked per struct by the layout tests.
        unsafe impl<R: $crate::gpu::Real> bytemuck::Zeroable for $t<R> {}
        // SAFETY: as above.
        unsafe impl<R: $crate::gpu::Real> bytemuck::Pod for $t<R> {}
    )*};
}
pub(crate) use real_pod;
