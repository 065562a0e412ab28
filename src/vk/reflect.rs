//! SPIR-V reflection: what a compiled shader declares, read from the module itself, so that
//! descriptor layouts, the accesses behind barriers, dispatch sizes and host parameter blocks
//! follow from the shader instead of a second description kept by hand.
//!
//! The modules are optimised and carry no debug names, so bindings are identified by their
//! (set, binding) numbers and block members by their order, offsets and types.

use ash::vk;

const MAGIC: u32 = 0x0723_0203;
const OP_ENTRY_POINT: u32 = 15;
const OP_EXECUTION_MODE: u32 = 16;
const OP_MEMBER_NAME: u32 = 6;
const OP_TYPE_INT: u32 = 21;
const OP_TYPE_FLOAT: u32 = 22;
const OP_TYPE_VECTOR: u32 = 23;
const OP_TYPE_MATRIX: u32 = 24;
const OP_TYPE_IMAGE: u32 = 25;
const OP_TYPE_SAMPLED_IMAGE: u32 = 27;
const OP_TYPE_ARRAY: u32 = 28;
const OP_TYPE_STRUCT: u32 = 30;
const OP_TYPE_POINTER: u32 = 32;
const OP_CONSTANT: u32 = 43;
const OP_VARIABLE: u32 = 59;
const OP_DECORATE: u32 = 71;
const OP_MEMBER_DECORATE: u32 = 72;

const DECORATION_BLOCK: u32 = 2;
const DECORATION_BUFFER_BLOCK: u32 = 3;
const DECORATION_MATRIX_STRIDE: u32 = 7;
const DECORATION_ARRAY_STRIDE: u32 = 6;
const DECORATION_NON_WRITABLE: u32 = 24;
const DECORATION_NON_READABLE: u32 = 25;
const DECORATION_BINDING: u32 = 33;
const DECORATION_DESCRIPTOR_SET: u32 = 34;
const DECORATION_OFFSET: u32 = 35;

const STORAGE_UNIFORM_CONSTANT: u32 = 0;
const STORAGE_UNIFORM: u32 = 2;
const STORAGE_PUSH_CONSTANT: u32 = 9;
const STORAGE_STORAGE_BUFFER: u32 = 12;

const EXECUTION_MODE_LOCAL_SIZE: u32 = 17;
const MODEL_VERTEX: u32 = 0;
const MODEL_FRAGMENT: u32 = 4;
const MODEL_GL_COMPUTE: u32 = 5;

/// What a descriptor binding holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DescriptorKind {
    UniformBuffer,
    StorageBuffer,
    /// A combined image sampler (`sampler2D`).
    SampledImage,
    /// A storage image (`image2D`).
    StorageImage,
}

impl DescriptorKind {
    pub fn descriptor_type(self) -> vk::DescriptorType {
        match self {
            DescriptorKind::UniformBuffer => vk::DescriptorType::UNIFORM_BUFFER,
            DescriptorKind::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
            DescriptorKind::SampledImage => vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
            DescriptorKind::StorageImage => vk::DescriptorType::STORAGE_IMAGE,
        }
    }
}

/// One descriptor binding of a module.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReflectedBinding {
    pub set: u32,
    pub binding: u32,
    pub kind: DescriptorKind,
    /// Array elements (1 for a plain binding).
    pub count: u32,
    /// Whether the shader may read and may write through it (`readonly` / `writeonly`
    /// qualifiers; uniform buffers and sampled images are read-only).
    pub reads: bool,
    pub writes: bool,
}

/// The scalar type of a block member.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Scalar {
    F32,
    I32,
    U32,
}

/// The type of a block member, as far as host mirrors need it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum GlslType {
    Scalar(Scalar),
    Vector(Scalar, u32),
    /// Column-major, `columns` columns of `rows` floats, `column_stride` bytes apart.
    Matrix {
        columns: u32,
        rows: u32,
        column_stride: u32,
    },
    /// An array of `len` elements `stride` bytes apart.
    Array {
        element: Scalar,
        components: u32,
        len: u32,
        stride: u32,
    },
}

impl GlslType {
    /// Bytes the member occupies from its offset (arrays and matrices up to the end of their
    /// last element, padding included, as std140/std430 lay them out).
    pub fn size_bytes(&self) -> u32 {
        match *self {
            GlslType::Scalar(_) => 4,
            GlslType::Vector(_, n) => 4 * n,
            GlslType::Matrix {
                columns,
                column_stride,
                ..
            } => columns * column_stride,
            GlslType::Array { len, stride, .. } => len * stride,
        }
    }
}

/// One member of a block: its name (empty when the module carries no debug names), offset and
/// type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlockMember {
    pub name: String,
    pub offset_bytes: u32,
    pub ty: GlslType,
}

/// A uniform or push-constant block.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlockLayout {
    pub members: Vec<BlockMember>,
}

impl BlockLayout {
    /// Bytes from the block's start to the end of its last member.
    pub fn extent_bytes(&self) -> u32 {
        self.members
            .iter()
            .map(|m| m.offset_bytes + m.ty.size_bytes())
            .max()
            .unwrap_or(0)
    }
}

/// Everything the crate reads from one module.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ShaderReflection {
    pub stage: vk::ShaderStageFlags,
    /// `local_size_x/y/z` of a compute shader.
    pub local_size: Option<[u32; 3]>,
    /// Sorted by (set, binding).
    pub bindings: Vec<ReflectedBinding>,
    pub push_constants: Option<BlockLayout>,
    /// Uniform blocks with their (set, binding).
    pub uniform_blocks: Vec<(u32, u32, BlockLayout)>,
}

/// The module's words, indexed by result id.
#[derive(Default)]
struct Parsed {
    model: Option<u32>,
    local_size: Option<[u32; 3]>,
    types: std::collections::BTreeMap<u32, Type>,
    constants: std::collections::BTreeMap<u32, u32>,
    variables: Vec<(u32, u32, u32)>, // (pointer type, variable id, storage class)
    decorations: Vec<(u32, u32, u32)>, // (target, decoration, first literal or 0)
    member_decorations: Vec<(u32, u32, u32, u32)>, // (struct, member, decoration, literal)
    member_names: Vec<(u32, u32, String)>,
}

#[derive(Clone, Debug)]
enum Type {
    Int { signed: bool },
    Float,
    Vector { component: u32, count: u32 },
    Matrix { column: u32, count: u32 },
    Image { sampled: u32 },
    SampledImage,
    Array { element: u32, length_id: u32 },
    Struct { members: Vec<u32> },
    Pointer { pointee: u32 },
    Other,
}

fn parse(words: &[u32]) -> Result<Parsed, String> {
    if words.len() < 5 || words[0] != MAGIC {
        return Err("not a SPIR-V module".into());
    }
    let mut p = Parsed::default();
    let mut i = 5;
    while i < words.len() {
        let count = (words[i] >> 16) as usize;
        let op = words[i] & 0xffff;
        if count == 0 || i + count > words.len() {
            return Err(format!("malformed instruction at word {i}"));
        }
        let a = &words[i + 1..i + count];
        let arg = |k: usize| a.get(k).copied().unwrap_or(0);
        match op {
            OP_ENTRY_POINT => p.model = Some(arg(0)),
            OP_EXECUTION_MODE if arg(1) == EXECUTION_MODE_LOCAL_SIZE => {
                p.local_size = Some([arg(2), arg(3), arg(4)])
            }
            OP_MEMBER_NAME if a.len() >= 3 => p.member_names.push((a[0], a[1], literal_string(&a[2..]))),
            OP_TYPE_INT => {
                p.types.insert(arg(0), Type::Int { signed: arg(2) == 1 });
            }
            OP_TYPE_FLOAT => {
                p.types.insert(arg(0), Type::Float);
            }
            OP_TYPE_VECTOR => {
                p.types.insert(
                    arg(0),
                    Type::Vector {
                        component: arg(1),
                        count: arg(2),
                    },
                );
            }
            OP_TYPE_MATRIX => {
                p.types.insert(
                    arg(0),
                    Type::Matrix {
                        column: arg(1),
                        count: arg(2),
                    },
                );
            }
            OP_TYPE_IMAGE => {
                p.types.insert(arg(0), Type::Image { sampled: arg(6) });
            }
            OP_TYPE_SAMPLED_IMAGE => {
                p.types.insert(arg(0), Type::SampledImage);
            }
            OP_TYPE_ARRAY => {
                p.types.insert(
                    arg(0),
                    Type::Array {
                        element: arg(1),
                        length_id: arg(2),
                    },
                );
            }
            OP_TYPE_STRUCT => {
                p.types.insert(
                    arg(0),
                    Type::Struct {
                        members: a.get(1..).unwrap_or_default().to_vec(),
                    },
                );
            }
            OP_TYPE_POINTER => {
                p.types.insert(arg(0), Type::Pointer { pointee: arg(2) });
            }
            OP_CONSTANT if a.len() >= 3 => {
                p.constants.insert(a[1], a[2]);
            }
            OP_VARIABLE if a.len() >= 3 => p.variables.push((a[0], a[1], a[2])),
            OP_DECORATE if a.len() >= 2 => p.decorations.push((a[0], a[1], arg(2))),
            OP_MEMBER_DECORATE if a.len() >= 3 => p.member_decorations.push((a[0], a[1], a[2], arg(3))),
            // Other opcodes only matter for their result ids, which nothing here refers to
            // except through the types above.
            _ if (OP_TYPE_INT..=OP_TYPE_POINTER).contains(&op) => {
                p.types.insert(arg(0), Type::Other);
            }
            _ => {}
        }
        i += count;
    }
    Ok(p)
}

impl Parsed {
    fn decorated(&self, target: u32, decoration: u32) -> bool {
        self.decorations
            .iter()
            .any(|&(t, d, _)| t == target && d == decoration)
    }

    fn decoration(&self, target: u32, decoration: u32) -> Option<u32> {
        self.decorations
            .iter()
            .find(|&&(t, d, _)| t == target && d == decoration)
            .map(|&(_, _, v)| v)
    }

    fn member_decoration(&self, s: u32, member: u32, decoration: u32) -> Option<u32> {
        self.member_decorations
            .iter()
            .find(|&&(t, m, d, _)| t == s && m == member && d == decoration)
            .map(|&(_, _, _, v)| v)
    }

    fn scalar(&self, id: u32) -> Result<Scalar, String> {
        match self.types.get(&id) {
            Some(Type::Float) => Ok(Scalar::F32),
            Some(Type::Int { signed: true }) => Ok(Scalar::I32),
            Some(Type::Int { signed: false }) => Ok(Scalar::U32),
            other => Err(format!("type {id} ({other:?}) is not a 32-bit scalar")),
        }
    }

    /// The type of member `member` of struct `s`, whose type id is `ty`.
    fn member_type(&self, s: u32, member: u32, ty: u32) -> Result<GlslType, String> {
        match self.types.get(&ty) {
            Some(Type::Vector { component, count }) => Ok(GlslType::Vector(self.scalar(*component)?, *count)),
            Some(Type::Matrix { column, count }) => {
                let rows = match self.types.get(column) {
                    Some(Type::Vector { count, .. }) => *count,
                    other => return Err(format!("matrix column {other:?}")),
                };
                let column_stride = self
                    .member_decoration(s, member, DECORATION_MATRIX_STRIDE)
                    .ok_or("matrix without a stride")?;
                Ok(GlslType::Matrix {
                    columns: *count,
                    rows,
                    column_stride,
                })
            }
            Some(Type::Array { element, length_id }) => {
                let (scalar, components) = match self.types.get(element) {
                    Some(Type::Vector { component, count }) => (self.scalar(*component)?, *count),
                    _ => (self.scalar(*element)?, 1),
                };
                Ok(GlslType::Array {
                    element: scalar,
                    components,
                    len: self.array_length(*length_id)?,
                    stride: self
                        .decoration(ty, DECORATION_ARRAY_STRIDE)
                        .ok_or("array without a stride")?,
                })
            }
            _ => Ok(GlslType::Scalar(self.scalar(ty)?)),
        }
    }

    fn array_length(&self, length_id: u32) -> Result<u32, String> {
        self.constants
            .get(&length_id)
            .copied()
            .ok_or_else(|| format!("array length {length_id} is not a constant"))
    }

    fn block(&self, s: u32) -> Result<BlockLayout, String> {
        let Some(Type::Struct { members }) = self.types.get(&s) else {
            return Err(format!("block type {s} is not a struct"));
        };
        let mut out = Vec::with_capacity(members.len());
        for (m, &ty) in (0u32..).zip(members) {
            let offset_bytes = self
                .member_decoration(s, m, DECORATION_OFFSET)
                .ok_or_else(|| format!("member {m} of block {s} has no offset"))?;
            let name = self
                .member_names
                .iter()
                .find(|(t, mm, _)| *t == s && *mm == m)
                .map(|(_, _, n)| n.clone())
                .unwrap_or_default();
            out.push(BlockMember {
                name,
                offset_bytes,
                ty: self.member_type(s, m, ty)?,
            });
        }
        Ok(BlockLayout { members: out })
    }

    /// Whether every member of struct `s` carries `decoration` (a `readonly` buffer decorates
    /// its members).
    fn all_members(&self, s: u32, decoration: u32) -> bool {
        match self.types.get(&s) {
            Some(Type::Struct { members }) => {
                !members.is_empty()
                    && (0..members.len() as u32).all(|m| self.member_decoration(s, m, decoration).is_some())
            }
            _ => false,
        }
    }
}

/// Reads the stage, workgroup size, descriptor bindings and parameter blocks of a module.
pub fn reflect(words: &[u32]) -> Result<ShaderReflection, String> {
    let p = parse(words)?;
    let stage = match p.model {
        Some(MODEL_VERTEX) => vk::ShaderStageFlags::VERTEX,
        Some(MODEL_FRAGMENT) => vk::ShaderStageFlags::FRAGMENT,
        Some(MODEL_GL_COMPUTE) => vk::ShaderStageFlags::COMPUTE,
        other => return Err(format!("entry point of execution model {other:?}")),
    };
    let mut bindings = Vec::new();
    let mut push_constants = None;
    let mut uniform_blocks = Vec::new();
    for &(pointer, var, storage) in &p.variables {
        let Some(Type::Pointer { pointee, .. }) = p.types.get(&pointer) else {
            continue;
        };
        let pointee = *pointee;
        if storage == STORAGE_PUSH_CONSTANT {
            push_constants = Some(p.block(pointee)?);
            continue;
        }
        if ![STORAGE_UNIFORM_CONSTANT, STORAGE_UNIFORM, STORAGE_STORAGE_BUFFER].contains(&storage) {
            continue;
        }
        let (Some(set), Some(binding)) = (
            p.decoration(var, DECORATION_DESCRIPTOR_SET),
            p.decoration(var, DECORATION_BINDING),
        ) else {
            continue;
        };
        // An array of descriptors: its element decides the kind.
        let (element, count) = match p.types.get(&pointee) {
            Some(Type::Array { element, length_id }) => (*element, p.array_length(*length_id)?),
            _ => (pointee, 1),
        };
        let var_reads = !p.decorated(var, DECORATION_NON_READABLE);
        let var_writes = !p.decorated(var, DECORATION_NON_WRITABLE);
        let (kind, reads, writes) = match (storage, p.types.get(&element)) {
            (STORAGE_UNIFORM_CONSTANT, Some(Type::SampledImage)) => {
                (DescriptorKind::SampledImage, true, false)
            }
            (STORAGE_UNIFORM_CONSTANT, Some(Type::Image { sampled: 2 })) => {
                (DescriptorKind::StorageImage, var_reads, var_writes)
            }
            (STORAGE_UNIFORM, _) if p.decorated(element, DECORATION_BLOCK) => {
                uniform_blocks.push((set, binding, p.block(element)?));
                (DescriptorKind::UniformBuffer, true, false)
            }
            (STORAGE_UNIFORM, _) if p.decorated(element, DECORATION_BUFFER_BLOCK) => (
                DescriptorKind::StorageBuffer,
                var_reads && !p.all_members(element, DECORATION_NON_READABLE),
                var_writes && !p.all_members(element, DECORATION_NON_WRITABLE),
            ),
            (STORAGE_STORAGE_BUFFER, _) => (
                DescriptorKind::StorageBuffer,
                var_reads && !p.all_members(element, DECORATION_NON_READABLE),
                var_writes && !p.all_members(element, DECORATION_NON_WRITABLE),
            ),
            (_, other) => {
                return Err(format!(
                    "binding {set}.{binding}: unsupported descriptor {other:?}"
                ))
            }
        };
        bindings.push(ReflectedBinding {
            set,
            binding,
            kind,
            count,
            reads,
            writes,
        });
    }
    bindings.sort_by_key(|b| (b.set, b.binding));
    uniform_blocks.sort_by_key(|(s, b, _)| (*s, *b));
    Ok(ShaderReflection {
        stage,
        local_size: p.local_size,
        bindings,
        push_constants,
        uniform_blocks,
    })
}

fn literal_string(words: &[u32]) -> String {
    let bytes: Vec<u8> = words
        .iter()
        .flat_map(|w| w.to_le_bytes())
        .take_while(|&b| b != 0)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_compiled_module_reflects() {
        for (name, words) in crate::shaders::ALL {
            let r = reflect(words).unwrap_or_else(|e| panic!("{name}: {e}"));
            if name.ends_with(".comp") {
                assert!(
                    r.local_size.is_some(),
                    "{name}: a compute shader has a workgroup size"
                );
            }
            for b in &r.bindings {
                assert_eq!(b.set, 0, "{name}: the crate binds one push-descriptor set");
            }
        }
    }

    #[test]
    fn qualifiers_become_accesses() {
        // blur.comp: the AO input is sampled, the output a write-only storage image.
        let words = crate::shaders::by_name("blur.comp").expect("compiled");
        let r = reflect(words).expect("reflects");
        let out = r
            .bindings
            .iter()
            .find(|b| b.kind == DescriptorKind::StorageImage)
            .expect("a storage image");
        assert!(out.writes && !out.reads, "{out:?}");
        assert!(r
            .bindings
            .iter()
            .filter(|b| b.kind == DescriptorKind::SampledImage)
            .all(|b| b.reads && !b.writes));
    }
}
