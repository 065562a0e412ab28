//! Accessor decoding: every window into a buffer is bounds-checked before it is read, and
//! integer components are dequantised by the glTF rules. Hand-written because the gltf crate's
//! reader computes its byte windows with unchecked arithmetic (a count of 0 or near
//! `usize::MAX` overflows) and asserts on short strides: a hostile file could panic it.

use glam::Vec3;
use gltf::accessor::{DataType, Dimensions};

use super::import::Ctx;
use super::{GltfError, MAX_ACCESSOR_ELEMENTS};

/// Number of components and a printable name of an accessor type.
fn components(d: Dimensions) -> usize {
    match d {
        Dimensions::Scalar => 1,
        Dimensions::Vec2 => 2,
        Dimensions::Vec3 => 3,
        Dimensions::Vec4 | Dimensions::Mat2 => 4,
        Dimensions::Mat3 => 9,
        Dimensions::Mat4 => 16,
    }
}

fn component_bytes(t: DataType) -> usize {
    match t {
        DataType::I8 | DataType::U8 => 1,
        DataType::I16 | DataType::U16 => 2,
        DataType::U32 | DataType::F32 => 4,
    }
}

/// One component at the start of `b` (which holds at least its bytes) as f32, applying the
/// glTF normalisation rules for normalised integers.
fn decode_component(b: &[u8], t: DataType, normalized: bool) -> f32 {
    match t {
        DataType::I8 => {
            let v = b[0] as i8 as f32;
            if normalized {
                (v / 127.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U8 => {
            let v = b[0] as f32;
            if normalized {
                v / 255.0
            } else {
                v
            }
        }
        DataType::I16 => {
            let v = i16::from_le_bytes([b[0], b[1]]) as f32;
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U16 => {
            let v = u16::from_le_bytes([b[0], b[1]]) as f32;
            if normalized {
                v / 65535.0
            } else {
                v
            }
        }
        DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
        DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

/// A checked window onto `count` elements of `elem_bytes` each, `stride` apart, inside a
/// buffer view. Returns the bytes from the first element to the end of the last.
fn view_window<'b>(
    ctx: &'b Ctx<'_>,
    accessor: usize,
    view: &gltf::buffer::View<'_>,
    offset: usize,
    count: usize,
    elem_bytes: usize,
    stride: Option<usize>,
) -> Result<(&'b [u8], usize), GltfError> {
    let oob = |reason: String| GltfError::AccessorOutOfBounds {
        file: ctx.file(),
        accessor,
        reason,
    };
    let stride = stride.unwrap_or(elem_bytes);
    if stride < elem_bytes {
        return Err(oob(format!(
            "byteStride {stride} is smaller than an element ({elem_bytes} bytes)"
        )));
    }
    let buffer_index = view.buffer().index();
    let buffer = ctx
        .buffers
        .get(buffer_index)
        .ok_or_else(|| GltfError::MissingBuffer {
            file: ctx.file(),
            buffer: buffer_index,
            reason: "not loaded".into(),
        })?;
    let view_start = view.offset();
    let view_end = view_start
        .checked_add(view.length())
        .filter(|&e| e <= buffer.len())
        .ok_or_else(|| {
            oob(format!(
                "buffer view {} ({} bytes at {view_start}) lies outside buffer {buffer_index} \
                 ({} bytes)",
                view.index(),
                view.length(),
                buffer.len()
            ))
        })?;
    let view_bytes = &buffer[view_start..view_end];
    if count == 0 {
        return Ok((&[], stride));
    }
    let needed = (count - 1)
        .checked_mul(stride)
        .and_then(|n| n.checked_add(elem_bytes))
        .and_then(|n| n.checked_add(offset))
        .filter(|&n| n <= view_bytes.len())
        .ok_or_else(|| {
            oob(format!(
                "{count} elements of {elem_bytes} bytes, stride {stride}, at offset {offset} do \
                 not fit in buffer view {} ({} bytes)",
                view.index(),
                view_bytes.len()
            ))
        })?;
    Ok((&view_bytes[offset..needed], stride))
}

/// Decodes an accessor into `count * components` floats (sparse substitution applied).
fn read_floats(ctx: &Ctx<'_>, acc: &gltf::Accessor<'_>) -> Result<Vec<f32>, GltfError> {
    let n = components(acc.dimensions());
    let t = acc.data_type();
    let comp = component_bytes(t);
    let elem = n * comp;
    let count = acc.count();
    let mut out = match acc.view() {
        Some(view) => {
            let (bytes, stride) =
                view_window(ctx, acc.index(), &view, acc.offset(), count, elem, view.stride())?;
            decode_elements(bytes, stride, count, n, t, acc.normalized())
        }
        None => {
            if count as u64 > MAX_ACCESSOR_ELEMENTS {
                return Err(GltfError::TooLarge {
                    file: ctx.file(),
                    what: "the element count of an accessor without buffer view",
                    count: count as u64,
                    limit: MAX_ACCESSOR_ELEMENTS,
                });
            }
            vec![0.0; count * n]
        }
    };
    if let Some(sparse) = acc.sparse() {
        apply_sparse(ctx, acc, &sparse, &mut out)?;
    }
    Ok(out)
}

fn decode_elements(
    bytes: &[u8],
    stride: usize,
    count: usize,
    n: usize,
    t: DataType,
    normalized: bool,
) -> Vec<f32> {
    let comp = component_bytes(t);
    let mut out = Vec::with_capacity(count * n);
    for e in 0..count {
        for c in 0..n {
            let at = e * stride + c * comp;
            out.push(decode_component(&bytes[at..at + comp], t, normalized));
        }
    }
    out
}

/// Replaces the elements listed by a sparse accessor.
fn apply_sparse(
    ctx: &Ctx<'_>,
    acc: &gltf::Accessor<'_>,
    sparse: &gltf::accessor::sparse::Sparse<'_>,
    out: &mut [f32],
) -> Result<(), GltfError> {
    use gltf::accessor::sparse::IndexType;
    let n = components(acc.dimensions());
    let t = acc.data_type();
    let count = sparse.count();
    let indices = sparse.indices();
    let index_type = match indices.index_type() {
        IndexType::U8 => DataType::U8,
        IndexType::U16 => DataType::U16,
        IndexType::U32 => DataType::U32,
    };
    let ib = component_bytes(index_type);
    let (index_bytes, _) = view_window(
        ctx,
        acc.index(),
        &indices.view(),
        indices.offset(),
        count,
        ib,
        None,
    )?;
    let values = sparse.values();
    let elem = n * component_bytes(t);
    let (value_bytes, _) = view_window(
        ctx,
        acc.index(),
        &values.view(),
        values.offset(),
        count,
        elem,
        None,
    )?;
    let decoded = decode_elements(value_bytes, elem, count, n, t, acc.normalized());
    for k in 0..count {
        let target = decode_index(&index_bytes[k * ib..], index_type) as usize;
        let dst = out
            .get_mut(target * n..target * n + n)
            .ok_or_else(|| GltfError::AccessorOutOfBounds {
                file: ctx.file(),
                accessor: acc.index(),
                reason: format!("sparse index {target} is not below count {}", acc.count()),
            })?;
        dst.copy_from_slice(&decoded[k * n..k * n + n]);
    }
    Ok(())
}

fn decode_index(b: &[u8], t: DataType) -> u32 {
    match t {
        DataType::U8 => b[0] as u32,
        DataType::U16 => u16::from_le_bytes([b[0], b[1]]) as u32,
        _ => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

/// The glTF name of a component type.
fn component_type_name(t: DataType) -> &'static str {
    match t {
        DataType::I8 => "BYTE",
        DataType::U8 => "UNSIGNED_BYTE",
        DataType::I16 => "SHORT",
        DataType::U16 => "UNSIGNED_SHORT",
        DataType::U32 => "UNSIGNED_INT",
        DataType::F32 => "FLOAT",
    }
}

/// Checks a POSITION or NORMAL accessor's component type: FLOAT in core glTF; with
/// `KHR_mesh_quantization` also (normalised or not) byte and short positions, and normalised
/// byte and short normals.
fn check_vertex_component_type(
    ctx: &Ctx<'_>,
    acc: &gltf::Accessor<'_>,
    semantic: &'static str,
) -> Result<(), GltfError> {
    let t = acc.data_type();
    if t == DataType::F32 {
        return Ok(());
    }
    let small_int = matches!(t, DataType::I8 | DataType::U8 | DataType::I16 | DataType::U16);
    let signed_normalized = matches!(t, DataType::I8 | DataType::I16) && acc.normalized();
    let quantized = match semantic {
        "NORMAL" => signed_normalized,
        _ => small_int,
    };
    if !quantized {
        return Err(GltfError::WrongAccessorType {
            file: ctx.file(),
            accessor: acc.index(),
            semantic,
            expected: if semantic == "NORMAL" {
                "FLOAT, or normalized BYTE or SHORT with KHR_mesh_quantization"
            } else {
                "FLOAT, or BYTE, UNSIGNED_BYTE, SHORT or UNSIGNED_SHORT with KHR_mesh_quantization"
            },
            found: format!(
                "{}{}",
                if acc.normalized() { "normalized " } else { "" },
                component_type_name(t)
            ),
        });
    }
    if !ctx.quantization {
        return Err(GltfError::QuantizedWithoutExtension {
            file: ctx.file(),
            accessor: acc.index(),
            name: acc.name().map(str::to_string),
            semantic,
            component_type: component_type_name(t),
        });
    }
    Ok(())
}

/// Reads a VEC3 accessor used as `semantic` (POSITION or NORMAL), dequantising integer
/// components as `KHR_mesh_quantization` defines.
pub(super) fn read_vec3(
    ctx: &Ctx<'_>,
    acc: &gltf::Accessor<'_>,
    semantic: &'static str,
) -> Result<Vec<Vec3>, GltfError> {
    if acc.dimensions() != Dimensions::Vec3 {
        return Err(GltfError::WrongAccessorType {
            file: ctx.file(),
            accessor: acc.index(),
            semantic,
            expected: "VEC3",
            found: format!("{:?} of {:?}", acc.dimensions(), acc.data_type()),
        });
    }
    check_vertex_component_type(ctx, acc, semantic)?;
    let floats = read_floats(ctx, acc)?;
    Ok(floats
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect())
}

/// Reads an index accessor: SCALAR of unsigned byte, short or int.
pub(super) fn read_indices(ctx: &Ctx<'_>, acc: &gltf::Accessor<'_>) -> Result<Vec<u32>, GltfError> {
    let t = acc.data_type();
    if acc.dimensions() != Dimensions::Scalar
        || !matches!(t, DataType::U8 | DataType::U16 | DataType::U32)
        || acc.sparse().is_some()
    {
        return Err(GltfError::WrongAccessorType {
            file: ctx.file(),
            accessor: acc.index(),
            semantic: "indices",
            expected: "SCALAR of unsigned byte, short or int, not sparse",
            found: format!("{:?} of {:?}", acc.dimensions(), t),
        });
    }
    let count = acc.count();
    let Some(view) = acc.view() else {
        // No buffer view: every index is 0 (degenerate but valid). Bounded like any
        // zero-filled accessor.
        if count as u64 > MAX_ACCESSOR_ELEMENTS {
            return Err(GltfError::TooLarge {
                file: ctx.file(),
                what: "the element count of an accessor without buffer view",
                count: count as u64,
                limit: MAX_ACCESSOR_ELEMENTS,
            });
        }
        return Ok(vec![0; count]);
    };
    let ib = component_bytes(t);
    let (bytes, stride) = view_window(ctx, acc.index(), &view, acc.offset(), count, ib, view.stride())?;
    Ok((0..count)
        .map(|k| decode_index(&bytes[k * stride..], t))
        .collect())
}
