//! Host mirrors of GLSL parameter blocks (uniform blocks and push constants).
//!
//! A mirror is declared once with [`gpu_block!`]: a `#[repr(C)]` plain-data struct
//! (`bytemuck::Pod`, so it is uploaded as its own bytes) that also lists each member's name,
//! offset and GLSL type. [`check_block`] compares that list with the block reflected from the
//! SPIR-V, so host and shader cannot drift apart unnoticed; the crate's tests run it for every
//! block of every shader. Members the shader does not declare (std140 padding) are named
//! `_pad...` and skipped.

use super::reflect::{BlockLayout, GlslType, Scalar};

/// One member of a host mirror.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostMember {
    pub name: &'static str,
    pub offset_bytes: usize,
    pub ty: GlslType,
}

/// A host struct that mirrors a GLSL block: its bytes are the block's.
pub trait GpuBlock: bytemuck::Pod {
    /// Every field in declaration order, padding included.
    const MEMBERS: &'static [HostMember];
}

/// No push constants.
impl GpuBlock for () {
    const MEMBERS: &'static [HostMember] = &[];
}

/// The GLSL type a host field stands for.
pub trait GlslField {
    const TYPE: GlslType;
}

macro_rules! glsl_fields {
    ($($t:ty => $v:expr),* $(,)?) => {
        $(impl GlslField for $t {
            const TYPE: GlslType = $v;
        })*
    };
}

glsl_fields! {
    f32 => GlslType::Scalar(Scalar::F32),
    i32 => GlslType::Scalar(Scalar::I32),
    u32 => GlslType::Scalar(Scalar::U32),
    [f32; 2] => GlslType::Vector(Scalar::F32, 2),
    [f32; 3] => GlslType::Vector(Scalar::F32, 3),
    [f32; 4] => GlslType::Vector(Scalar::F32, 4),
    [i32; 2] => GlslType::Vector(Scalar::I32, 2),
    [i32; 4] => GlslType::Vector(Scalar::I32, 4),
    [u32; 2] => GlslType::Vector(Scalar::U32, 2),
    [u32; 3] => GlslType::Vector(Scalar::U32, 3),
    [[f32; 4]; 4] => GlslType::Matrix { columns: 4, rows: 4, column_stride: 16 },
}

/// Declares a host mirror of a GLSL block: the struct with `#[repr(C)]`, `Pod`, `Zeroable`,
/// `Clone`, `Copy`, `Debug`, `PartialEq`, and its [`GpuBlock`] member list.
macro_rules! gpu_block {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $( $(#[$fmeta:meta])* $fvis:vis $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        $vis struct $name {
            $( $(#[$fmeta])* $fvis $field: $ty ),*
        }
        impl $crate::vk::GpuBlock for $name {
            const MEMBERS: &'static [$crate::vk::HostMember] = &[
                $( $crate::vk::HostMember {
                    name: stringify!($field),
                    offset_bytes: std::mem::offset_of!($name, $field),
                    ty: <$ty as $crate::vk::GlslField>::TYPE,
                } ),*
            ];
        }
    };
}

pub(crate) use gpu_block;

/// Where a host block sits in its shaders, for the crate's block test: the push constants, or
/// the uniform block at a binding of set 0.
#[cfg(test)]
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlockEntry {
    pub name: &'static str,
    pub shaders: &'static [&'static str],
    pub uniform_binding: Option<u32>,
    pub members: &'static [HostMember],
    pub size_bytes: usize,
}

#[cfg(test)]
impl BlockEntry {
    pub const fn push<B: GpuBlock>(name: &'static str, shaders: &'static [&'static str]) -> Self {
        Self {
            name,
            shaders,
            uniform_binding: None,
            members: B::MEMBERS,
            size_bytes: std::mem::size_of::<B>(),
        }
    }

    pub const fn uniform<B: GpuBlock>(
        name: &'static str,
        shaders: &'static [&'static str],
        binding: u32,
    ) -> Self {
        Self {
            name,
            shaders,
            uniform_binding: Some(binding),
            members: B::MEMBERS,
            size_bytes: std::mem::size_of::<B>(),
        }
    }
}

/// Compares a host mirror with one shader's reflected block: every member the shader kept
/// (the optimiser may drop members a stage never reads) sits at a host member's offset with
/// the same type (and name, where the module carries names), and the host struct covers the
/// block. Returns the host members matched; `Err` says the first difference.
pub(crate) fn check_block(
    members: &[HostMember],
    size_bytes: usize,
    block: &BlockLayout,
) -> Result<Vec<&'static str>, String> {
    let host: Vec<&HostMember> = members.iter().filter(|m| !m.name.starts_with("_pad")).collect();
    let mut matched = Vec::new();
    for s in &block.members {
        let h = host
            .iter()
            .find(|h| h.offset_bytes as u32 == s.offset_bytes)
            .ok_or_else(|| {
                format!(
                    "the shader's member {:?} at byte {} has no host member",
                    s.name, s.offset_bytes
                )
            })?;
        if h.ty != s.ty || (!s.name.is_empty() && s.name != h.name) {
            return Err(format!(
                "host member {} at byte {} as {:?}, the shader's {:?} as {:?}",
                h.name, h.offset_bytes, h.ty, s.name, s.ty
            ));
        }
        matched.push(h.name);
    }
    if (size_bytes as u32) < block.extent_bytes() {
        return Err(format!(
            "host struct of {size_bytes} bytes, the block reaches byte {}",
            block.extent_bytes()
        ));
    }
    Ok(matched)
}
