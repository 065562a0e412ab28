//! Just enough SPIR-V reflection to check host parameter structs against shader blocks: the
//! member names and byte offsets of a module's push-constant block.

const MAGIC: u32 = 0x0723_0203;
const OP_MEMBER_NAME: u32 = 6;
const OP_TYPE_POINTER: u32 = 32;
const OP_VARIABLE: u32 = 59;
const OP_MEMBER_DECORATE: u32 = 72;
const DECORATION_OFFSET: u32 = 35;
const STORAGE_CLASS_PUSH_CONSTANT: u32 = 9;

/// One member of a block: its name (empty if the module carries no debug names) and offset.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlockMember {
    pub name: String,
    pub offset_bytes: u32,
}

/// The members of the push-constant block of `words`, in declaration order; `None` if the
/// module has no push constants or is not SPIR-V.
pub fn push_constant_members(words: &[u32]) -> Option<Vec<BlockMember>> {
    if words.len() < 5 || words[0] != MAGIC {
        return None;
    }
    let mut pointers = Vec::new(); // (pointer id, storage class, pointee)
    let mut variables = Vec::new(); // (pointer type, storage class)
    let mut names = Vec::new(); // (struct id, member, name)
    let mut offsets = Vec::new(); // (struct id, member, offset)
    let mut i = 5;
    while i < words.len() {
        let count = (words[i] >> 16) as usize;
        let op = words[i] & 0xffff;
        if count == 0 || i + count > words.len() {
            return None;
        }
        let args = &words[i + 1..i + count];
        match op {
            OP_TYPE_POINTER if args.len() >= 3 => pointers.push((args[0], args[1], args[2])),
            OP_VARIABLE if args.len() >= 3 => variables.push((args[0], args[2])),
            OP_MEMBER_NAME if args.len() >= 3 => names.push((args[0], args[1], literal_string(&args[2..]))),
            OP_MEMBER_DECORATE if args.len() >= 4 && args[2] == DECORATION_OFFSET => {
                offsets.push((args[0], args[1], args[3]))
            }
            _ => {}
        }
        i += count;
    }
    let block = variables
        .iter()
        .find(|(_, sc)| *sc == STORAGE_CLASS_PUSH_CONSTANT)
        .and_then(|(ty, _)| {
            pointers
                .iter()
                .find(|(id, _, _)| id == ty)
                .map(|(_, _, pointee)| *pointee)
        })?;
    let mut members: Vec<(u32, BlockMember)> = offsets
        .iter()
        .filter(|(s, _, _)| *s == block)
        .map(|(_, m, off)| {
            let name = names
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
    Some(members.into_iter().map(|(_, b)| b).collect())
}

fn literal_string(words: &[u32]) -> String {
    let bytes: Vec<u8> = words
        .iter()
        .flat_map(|w| w.to_le_bytes())
        .take_while(|&b| b != 0)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}
