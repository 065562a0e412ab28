//! Just enough SPIR-V reflection to check host parameter structs against shader blocks: the
//! member names and byte offsets of a module's push-constant block.

const MAGIC: u32 = 0x0723_0203;
const OP_MEMBER_NAME: u32 = 6;
const OP_TYPE_POINTER: u32 = 32;
const OP_VARIABLE: u32 = 59;
const OP_DECORATE: u32 = 71;
const OP_MEMBER_DECORATE: u32 = 72;
const DECORATION_BINDING: u32 = 33;
const DECORATION_DESCRIPTOR_SET: u32 = 34;
const STORAGE_CLASS_UNIFORM: u32 = 2;
const DECORATION_OFFSET: u32 = 35;
const STORAGE_CLASS_PUSH_CONSTANT: u32 = 9;

/// One member of a block: its name (empty if the module carries no debug names) and offset.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlockMember {
    pub name: String,
    pub offset_bytes: u32,
}

/// What the parser keeps of a module.
#[derive(Default)]
struct Module {
    pointers: Vec<(u32, u32, u32)>,    // (pointer id, storage class, pointee)
    variables: Vec<(u32, u32, u32)>,   // (pointer type, variable id, storage class)
    decorations: Vec<(u32, u32, u32)>, // (target, decoration, first literal)
    names: Vec<(u32, u32, String)>,    // (struct id, member, name)
    offsets: Vec<(u32, u32, u32)>,     // (struct id, member, offset)
}

fn parse(words: &[u32]) -> Option<Module> {
    if words.len() < 5 || words[0] != MAGIC {
        return None;
    }
    let mut m = Module::default();
    let mut i = 5;
    while i < words.len() {
        let count = (words[i] >> 16) as usize;
        let op = words[i] & 0xffff;
        if count == 0 || i + count > words.len() {
            return None;
        }
        let args = &words[i + 1..i + count];
        match op {
            OP_TYPE_POINTER if args.len() >= 3 => m.pointers.push((args[0], args[1], args[2])),
            OP_VARIABLE if args.len() >= 3 => m.variables.push((args[0], args[1], args[2])),
            OP_DECORATE if args.len() >= 3 => m.decorations.push((args[0], args[1], args[2])),
            OP_MEMBER_NAME if args.len() >= 3 => m.names.push((args[0], args[1], literal_string(&args[2..]))),
            OP_MEMBER_DECORATE if args.len() >= 4 && args[2] == DECORATION_OFFSET => {
                m.offsets.push((args[0], args[1], args[3]))
            }
            _ => {}
        }
        i += count;
    }
    Some(m)
}

impl Module {
    fn pointee(&self, pointer_type: u32) -> Option<u32> {
        self.pointers
            .iter()
            .find(|(id, _, _)| *id == pointer_type)
            .map(|(_, _, p)| *p)
    }

    fn decoration(&self, target: u32, decoration: u32) -> Option<u32> {
        self.decorations
            .iter()
            .find(|(t, d, _)| *t == target && *d == decoration)
            .map(|(_, _, v)| *v)
    }

    fn members(&self, block: u32) -> Vec<BlockMember> {
        let mut members: Vec<(u32, BlockMember)> = self
            .offsets
            .iter()
            .filter(|(s, _, _)| *s == block)
            .map(|(_, m, off)| {
                let name = self
                    .names
                    .iter()
                    .find(|(s, mm, _)| *s == block && mm == m)
                    .map(|(_, _, n)| n.clone())
                    .unwrap_or_default();
                (
                    *m,
                    BlockMember {
                        name,
                        offset_bytes: *off,
                    },
                )
            })
            .collect();
        members.sort_by_key(|(m, _)| *m);
        members.into_iter().map(|(_, b)| b).collect()
    }
}

/// The members of the push-constant block of `words`, in declaration order; `None` if the
/// module has no push constants or is not SPIR-V.
pub fn push_constant_members(words: &[u32]) -> Option<Vec<BlockMember>> {
    let m = parse(words)?;
    let block = m
        .variables
        .iter()
        .find(|(_, _, sc)| *sc == STORAGE_CLASS_PUSH_CONSTANT)
        .and_then(|(ty, _, _)| m.pointee(*ty))?;
    Some(m.members(block))
}

/// The member offsets of the uniform block at (set, binding), in declaration order.
pub fn uniform_block_offsets(words: &[u32], set: u32, binding: u32) -> Option<Vec<u32>> {
    let m = parse(words)?;
    let block = m
        .variables
        .iter()
        .find(|(_, id, sc)| {
            *sc == STORAGE_CLASS_UNIFORM
                && m.decoration(*id, DECORATION_DESCRIPTOR_SET) == Some(set)
                && m.decoration(*id, DECORATION_BINDING) == Some(binding)
        })
        .and_then(|(ty, _, _)| m.pointee(*ty))?;
    Some(m.members(block).into_iter().map(|b| b.offset_bytes).collect())
}

fn literal_string(words: &[u32]) -> String {
    let bytes: Vec<u8> = words
        .iter()
        .flat_map(|w| w.to_le_bytes())
        .take_while(|&b| b != 0)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}
