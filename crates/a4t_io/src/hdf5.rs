//! HDF5 datasets as h5py writes them, read without the HDF5 C library.
//!
//! ClearGrasp's `api/depth_completion_api.py` hands depth2depth its normals as
//! `h5py.File(path, 'w').create_dataset('/result', data=normals)` (float32, `(3, H, W)`),
//! so the drop-in must read that file. This is a reader for the layouts h5py produces, not
//! a general HDF5 library; everything else is refused with an error that names the feature.
//! Format reference: "HDF5 File Format Specification Version 3.0" (The HDF Group), sections
//! cited per function.
//!
//! Read:
//! - superblock versions 0 and 1 (h5py's default, `libver='earliest'`) and 2 and 3
//!   (`libver='latest'`), also behind a user block;
//! - groups as symbol tables (version 1 B-tree + local heap) or as compact link messages;
//! - object headers versions 1 and 2, with continuation blocks;
//! - datasets of IEEE float (32/64-bit) or integer (8–64-bit) elements, either byte order,
//!   stored compact, contiguous, or chunked with a version 1 B-tree (layout message 3) or
//!   a single chunk or implicit index (layout message 4); filters deflate (gzip), shuffle and
//!   fletcher32.
//!
//! Refused by name: dense groups (fractal heaps), soft and external links, the fixed-array,
//! extensible-array and v2 B-tree chunk indexes, other filters (szip, lzf, …), other types.
//!
//! Hostile files: every address and length is checked against the file, every allocation is
//! bounded by [`MAX_HDF5_BYTES`] and by what the file can hold, and tree walks have depth
//! and node limits, so a corrupt or crafted file is an error, never a panic or a hang.

use crate::{IoError, npy::NpyArray};
use std::path::Path;

/// The largest dataset read, in bytes of its elements (1 GiB: normals at 8192x8192x3 float32
/// would be 768 MiB); a header claiming more is refused before anything is allocated.
pub const MAX_HDF5_BYTES: usize = 1 << 30;

/// Deflate's largest expansion, rounded up (zlib technical details: 1032:1).
const MAX_INFLATE_RATIO: usize = 1040;

/// Deepest B-tree accepted (a real file of any size needs fewer than 10 levels).
const MAX_TREE_DEPTH: usize = 32;
/// Most tree nodes, header blocks and chunks visited in one read (bounds a cyclic file).
const MAX_NODES: usize = 1 << 20;

const SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";
const UNDEFINED: u64 = u64::MAX;

/// Reads dataset `name` (an absolute path such as `/result`, or a name in the root group)
/// as float32 values in C order, with its shape.
pub fn read_f32(path: &Path, name: &str) -> Result<NpyArray, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    let file = File::open(&bytes).map_err(|reason| IoError::decode(path, reason))?;
    file.read_dataset(name)
        .map_err(|reason| IoError::decode(path, reason))
}

/// The names of the root group's members (for an error that lists what the file holds).
pub fn root_names(path: &Path) -> Result<Vec<String>, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    let file = File::open(&bytes).map_err(|reason| IoError::decode(path, reason))?;
    let mut visits = 0;
    file.group_members(file.root, &mut visits)
        .map(|m| m.into_iter().map(|(n, _)| n).collect())
        .map_err(|reason| IoError::decode(path, reason))
}

type R<T> = Result<T, String>;

/// A parsed file: its bytes and the sizes its superblock sets.
struct File<'a> {
    bytes: &'a [u8],
    /// Where address 0 is (the superblock's base address; a user block moves it).
    base: u64,
    offset_size: usize,
    length_size: usize,
    /// Root group object header address.
    root: u64,
}

/// A little-endian cursor over a bounded slice.
struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }
    fn take(&mut self, n: usize) -> R<&'a [u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or("truncated structure")?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn skip(&mut self, n: usize) -> R<()> {
        self.take(n).map(|_| ())
    }
    fn u8(&mut self) -> R<u8> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> R<u16> {
        Ok(self.uint(2)? as u16)
    }
    fn u32(&mut self) -> R<u32> {
        Ok(self.uint(4)? as u32)
    }
    /// An unsigned little-endian integer of `n` ≤ 8 bytes.
    fn uint(&mut self, n: usize) -> R<u64> {
        if n > 8 {
            return Err(format!("{n}-byte integers are not supported"));
        }
        Ok(self
            .take(n)?
            .iter()
            .rev()
            .fold(0u64, |a, &b| (a << 8) | b as u64))
    }
    fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
}

/// One object header message: its type and body.
struct Message<'a> {
    kind: u16,
    body: &'a [u8],
}

/// What a dataset's messages say.
#[derive(Default)]
struct DatasetInfo<'a> {
    shape: Option<Vec<usize>>,
    element: Option<Element>,
    layout: Option<&'a [u8]>,
    filters: Vec<Filter>,
}

/// An element type (datatype message class 0 or 1).
#[derive(Clone, Copy)]
struct Element {
    size: usize,
    big_endian: bool,
    kind: ElementKind,
}

#[derive(Clone, Copy, PartialEq)]
enum ElementKind {
    Float,
    Signed,
    Unsigned,
}

/// One filter of a pipeline (filter pipeline message).
struct Filter {
    id: u16,
    client: Vec<u32>,
}

impl<'a> File<'a> {
    /// Finds the superblock (at 0 or a power of two from 512: spec §III.A) and reads it.
    fn open(bytes: &'a [u8]) -> R<Self> {
        let mut at = 0usize;
        loop {
            if bytes.len() < at + 8 {
                return Err("not an HDF5 file (no superblock signature)".into());
            }
            if &bytes[at..at + 8] == SIGNATURE {
                break;
            }
            at = if at == 0 { 512 } else { at * 2 };
        }
        let mut c = Cursor::new(&bytes[at + 8..]);
        let version = c.u8()?;
        match version {
            // Spec §III.A.1, superblock versions 0 and 1.
            0 | 1 => {
                c.skip(4)?; // free-space, root symbol table, reserved, shared header versions
                let offset_size = c.u8()? as usize;
                let length_size = c.u8()? as usize;
                check_sizes(offset_size, length_size)?;
                c.skip(1 + 2 + 2 + 4)?; // reserved, leaf K, internal K, flags
                if version == 1 {
                    c.skip(4)?; // indexed storage K, reserved
                }
                let base = c.uint(offset_size)?;
                c.skip(3 * offset_size)?; // free space, end of file, driver info
                // Root group symbol table entry: link name offset, object header address.
                c.skip(offset_size)?;
                let root = c.uint(offset_size)?;
                Ok(Self {
                    bytes,
                    base: base.max(at as u64),
                    offset_size,
                    length_size,
                    root,
                })
            }
            // Spec §III.A.2, superblock versions 2 and 3.
            2 | 3 => {
                let offset_size = c.u8()? as usize;
                let length_size = c.u8()? as usize;
                check_sizes(offset_size, length_size)?;
                c.skip(1)?; // consistency flags
                let base = c.uint(offset_size)?;
                c.skip(2 * offset_size)?; // superblock extension, end of file
                let root = c.uint(offset_size)?;
                Ok(Self {
                    bytes,
                    base: base.max(at as u64),
                    offset_size,
                    length_size,
                    root,
                })
            }
            v => Err(format!("superblock version {v} is not supported")),
        }
    }

    /// The bytes from file address `addr` to the end of the file.
    fn at(&self, addr: u64) -> R<&'a [u8]> {
        let start = self
            .base
            .checked_add(addr)
            .filter(|&s| s <= self.bytes.len() as u64)
            .ok_or_else(|| format!("address {addr} lies outside the file"))?;
        Ok(&self.bytes[start as usize..])
    }

    /// `len` bytes at file address `addr`.
    fn slice(&self, addr: u64, len: u64) -> R<&'a [u8]> {
        let rest = self.at(addr)?;
        if len > rest.len() as u64 {
            return Err(format!(
                "{len} bytes at address {addr} run past the end of the file"
            ));
        }
        Ok(&rest[..len as usize])
    }

    fn offset(&self, c: &mut Cursor) -> R<u64> {
        c.uint(self.offset_size)
    }
    fn length(&self, c: &mut Cursor) -> R<u64> {
        c.uint(self.length_size)
    }

    /// The messages of the object header at `addr`, continuation blocks followed
    /// (spec §IV.A.1: version 1 and version 2 "OHDR" headers).
    fn messages(&self, addr: u64, visits: &mut usize) -> R<Vec<Message<'a>>> {
        let head = self.at(addr)?;
        let mut out = Vec::new();
        // Blocks still to read: (address, length, is a v2 "OCHK" block).
        let mut pending: Vec<(u64, u64)> = Vec::new();
        let v2 = head.starts_with(b"OHDR");
        if v2 {
            let mut c = Cursor::new(head);
            c.skip(4)?;
            let version = c.u8()?;
            if version != 2 {
                return Err(format!("object header version {version} is not supported"));
            }
            let flags = c.u8()?;
            if flags & 0x20 != 0 {
                c.skip(16)?; // times
            }
            if flags & 0x10 != 0 {
                c.skip(4)?; // attribute phase change
            }
            let chunk0 = c.uint(1 << (flags & 3))?;
            let start = c.pos;
            let block = head
                .get(start..)
                .and_then(|b| b.get(..usize::try_from(chunk0).ok()?))
                .ok_or("object header runs past the end of the file")?;
            self.v2_messages(block, flags, &mut out, &mut pending)?;
            while let Some((a, len)) = pending.pop() {
                bump(visits)?;
                let blk = self.slice(a, len)?;
                let body = blk
                    .strip_prefix(b"OCHK")
                    .ok_or("continuation block without its OCHK signature")?;
                let body = &body[..body.len().saturating_sub(4)]; // checksum
                self.v2_messages(body, flags, &mut out, &mut pending)?;
            }
        } else {
            let mut c = Cursor::new(head);
            let version = c.u8()?;
            if version != 1 {
                return Err(format!(
                    "object header version {version} at address {addr} is not supported"
                ));
            }
            c.skip(1)?;
            c.skip(2 + 4)?; // message count (continuations are followed instead), references
            let size = c.u32()? as u64;
            // The messages start 8-byte aligned after the 12-byte prefix.
            pending.push((addr + 16, size));
            while let Some((a, len)) = pending.pop() {
                bump(visits)?;
                let blk = self.slice(a, len)?;
                let mut m = Cursor::new(blk);
                while m.remaining() >= 8 {
                    let kind = m.u16()?;
                    let size = m.u16()? as usize;
                    m.skip(4)?; // flags, reserved
                    let body = m.take(size)?;
                    self.push_message(kind, body, &mut out, &mut pending)?;
                }
            }
        }
        Ok(out)
    }

    /// Version 2 messages of one block (type 1 byte, size 2, flags 1, [order 2]).
    fn v2_messages(
        &self,
        block: &'a [u8],
        header_flags: u8,
        out: &mut Vec<Message<'a>>,
        pending: &mut Vec<(u64, u64)>,
    ) -> R<()> {
        let prefix = if header_flags & 0x04 != 0 { 6 } else { 4 };
        let mut m = Cursor::new(block);
        while m.remaining() >= prefix {
            let kind = m.u8()? as u16;
            let size = m.u16()? as usize;
            m.skip(prefix - 3)?;
            let body = m.take(size)?;
            self.push_message(kind, body, out, pending)?;
        }
        Ok(())
    }

    fn push_message(
        &self,
        kind: u16,
        body: &'a [u8],
        out: &mut Vec<Message<'a>>,
        pending: &mut Vec<(u64, u64)>,
    ) -> R<()> {
        if kind == 0x10 {
            // Continuation (spec §IV.A.2.q): offset, length.
            let mut c = Cursor::new(body);
            pending.push((self.offset(&mut c)?, self.length(&mut c)?));
        } else {
            out.push(Message { kind, body });
        }
        if out.len() + pending.len() > MAX_NODES {
            return Err("too many object header messages".into());
        }
        Ok(())
    }

    /// The members of the group whose object header is at `addr`: (name, header address).
    fn group_members(&self, addr: u64, visits: &mut usize) -> R<Vec<(String, u64)>> {
        let messages = self.messages(addr, visits)?;
        let mut members = Vec::new();
        for msg in &messages {
            match msg.kind {
                // Symbol table message (spec §IV.A.2.r): v1 B-tree and local heap.
                0x11 => {
                    let mut c = Cursor::new(msg.body);
                    let btree = self.offset(&mut c)?;
                    let heap = self.offset(&mut c)?;
                    let names = self.local_heap(heap)?;
                    self.walk_group_btree(btree, names, 0, &mut members, visits)?;
                }
                // Link message (spec §IV.A.2.g).
                0x06 => members.push(self.link(msg.body)?),
                // Link info (spec §IV.A.2.f): a fractal heap address means dense storage.
                0x02 => {
                    let mut c = Cursor::new(msg.body);
                    c.skip(1)?;
                    let flags = c.u8()?;
                    if flags & 1 != 0 {
                        c.skip(8)?;
                    }
                    if self.offset(&mut c)? != UNDEFINED {
                        return Err(
                            "dense group storage (fractal heap) is not supported; write the file with h5py's default libver"
                                .into(),
                        );
                    }
                }
                _ => {}
            }
        }
        Ok(members)
    }

    /// A hard link's name and target (spec §IV.A.2.g).
    fn link(&self, body: &[u8]) -> R<(String, u64)> {
        let mut c = Cursor::new(body);
        c.skip(1)?; // version
        let flags = c.u8()?;
        let link_type = if flags & 0x08 != 0 { c.u8()? } else { 0 };
        if flags & 0x04 != 0 {
            c.skip(8)?;
        }
        if flags & 0x10 != 0 {
            c.skip(1)?;
        }
        let name_len = c.uint(1 << (flags & 3))? as usize;
        let name = String::from_utf8_lossy(c.take(name_len)?).into_owned();
        match link_type {
            0 => Ok((name, self.offset(&mut c)?)),
            1 => Err(format!("'{name}' is a soft link, which is not supported")),
            t => Err(format!(
                "'{name}' is an external or user-defined link (type {t}), which is not supported"
            )),
        }
    }

    /// The data segment of the local heap at `addr` (spec §III.D).
    fn local_heap(&self, addr: u64) -> R<&'a [u8]> {
        let mut c = Cursor::new(self.at(addr)?);
        if c.take(4)? != b"HEAP" {
            return Err("local heap without its HEAP signature".into());
        }
        c.skip(4)?;
        let size = self.length(&mut c)?;
        self.length(&mut c)?;
        let data = self.offset(&mut c)?;
        self.slice(data, size)
    }

    /// The header of a version 1 B-tree node (spec §III.A.1): checks the signature, the
    /// node type and the depth, skips the sibling addresses, and returns a cursor at the
    /// first key with the node's level and entry count.
    fn btree_node(
        &self,
        addr: u64,
        kind: BTreeKind,
        depth: usize,
        visits: &mut usize,
    ) -> R<(Cursor<'a>, u8, usize)> {
        let what = kind.name();
        bump(visits)?;
        if depth > MAX_TREE_DEPTH {
            return Err(format!("{what} B-tree is deeper than any real file's"));
        }
        let mut c = Cursor::new(self.at(addr)?);
        if c.take(4)? != b"TREE" {
            return Err(format!("{what} B-tree node without its TREE signature"));
        }
        if c.u8()? != kind as u8 {
            return Err(format!("{what} B-tree node of the wrong type"));
        }
        let level = c.u8()?;
        let entries = c.u16()? as usize;
        c.skip(2 * self.offset_size)?; // siblings
        Ok((c, level, entries))
    }

    /// Walks a group's version 1 B-tree (spec §III.A.1, node type 0) down to its symbol
    /// table nodes (spec §III.C).
    fn walk_group_btree(
        &self,
        addr: u64,
        names: &[u8],
        depth: usize,
        out: &mut Vec<(String, u64)>,
        visits: &mut usize,
    ) -> R<()> {
        let (mut c, level, entries) = self.btree_node(addr, BTreeKind::Group, depth, visits)?;
        for _ in 0..entries {
            self.length(&mut c)?; // key
            let child = self.offset(&mut c)?;
            if level > 0 {
                self.walk_group_btree(child, names, depth + 1, out, visits)?;
            } else {
                self.symbol_node(child, names, out, visits)?;
            }
        }
        Ok(())
    }

    /// A symbol table node's entries (spec §III.C, §III.D for the entry).
    fn symbol_node(
        &self,
        addr: u64,
        names: &[u8],
        out: &mut Vec<(String, u64)>,
        visits: &mut usize,
    ) -> R<()> {
        bump(visits)?;
        let mut c = Cursor::new(self.at(addr)?);
        if c.take(4)? != b"SNOD" {
            return Err("symbol table node without its SNOD signature".into());
        }
        c.skip(2)?;
        let count = c.u16()? as usize;
        for _ in 0..count {
            let name_at = self.offset(&mut c)? as usize;
            let header = self.offset(&mut c)?;
            c.skip(4 + 4 + 16)?; // cache type, reserved, scratch pad
            let rest = names
                .get(name_at..)
                .ok_or("a symbol's name lies outside its heap")?;
            let end = rest.iter().position(|&b| b == 0).unwrap_or(rest.len());
            out.push((String::from_utf8_lossy(&rest[..end]).into_owned(), header));
        }
        Ok(())
    }

    /// Resolves `name` from the root and reads the dataset there.
    fn read_dataset(&self, name: &str) -> R<NpyArray> {
        let mut visits = 0;
        let mut addr = self.root;
        let parts: Vec<&str> = name.split('/').filter(|p| !p.is_empty()).collect();
        if parts.is_empty() {
            return Err("no dataset name given".into());
        }
        for (i, part) in parts.iter().enumerate() {
            let members = self.group_members(addr, &mut visits)?;
            addr = match members.iter().find(|(n, _)| n == part) {
                Some((_, a)) => *a,
                None => {
                    let here = format!("/{}", parts[..i].join("/"));
                    let list: Vec<&str> = members.iter().map(|(n, _)| n.as_str()).collect();
                    return Err(format!(
                        "no '{part}' in group '{here}' (it holds: {})",
                        if list.is_empty() {
                            "nothing".to_string()
                        } else {
                            list.join(", ")
                        }
                    ));
                }
            };
        }
        self.dataset_at(addr, name, &mut visits)
    }

    /// Reads the dataset whose object header is at `addr`.
    fn dataset_at(&self, addr: u64, name: &str, visits: &mut usize) -> R<NpyArray> {
        let messages = self.messages(addr, visits)?;
        let mut info = DatasetInfo::default();
        for m in &messages {
            match m.kind {
                0x01 => info.shape = Some(dataspace(m.body)?),
                0x03 => info.element = Some(datatype(m.body)?),
                0x08 => info.layout = Some(m.body),
                0x0B => info.filters = filter_pipeline(m.body)?,
                _ => {}
            }
        }
        let (Some(shape), Some(element), Some(layout)) = (info.shape, info.element, info.layout)
        else {
            return Err(format!("'{name}' is not a dataset (a group?)"));
        };
        let count = shape
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .filter(|n| {
                n.checked_mul(element.size)
                    .is_some_and(|b| b <= MAX_HDF5_BYTES)
            })
            .ok_or_else(|| {
                format!(
                    "'{name}' claims shape {shape:?} of {}-byte elements; a4t reads at most {MAX_HDF5_BYTES} bytes",
                    element.size
                )
            })?;
        // Deflate expands at most about 1032:1 (zlib's technical notes), so no layout can
        // hold more element bytes than that multiple of the file's length.
        let total = count * element.size;
        if total / MAX_INFLATE_RATIO > self.bytes.len() {
            return Err(format!(
                "'{name}' claims shape {shape:?} ({total} bytes) in a file of {} bytes",
                self.bytes.len()
            ));
        }
        let raw = self.layout_bytes(layout, &shape, element, &info.filters, count, visits)?;
        Ok(NpyArray {
            shape,
            data: decode_elements(&raw, element),
        })
    }

    /// The dataset's element bytes in C order, from its layout message (spec §IV.A.2.i).
    fn layout_bytes(
        &self,
        layout: &[u8],
        shape: &[usize],
        element: Element,
        filters: &[Filter],
        count: usize,
        visits: &mut usize,
    ) -> R<Vec<u8>> {
        let total = count * element.size;
        let mut c = Cursor::new(layout);
        let version = c.u8()?;
        match version {
            3 | 4 => {}
            1 | 2 => {
                return Err(format!(
                    "data layout message version {version} (HDF5 before 1.6.3) is not supported"
                ));
            }
            v => {
                return Err(format!(
                    "data layout message version {v} (HDF5 2.0's chunk index, h5py libver='latest') is not supported; write the file with h5py's default libver"
                ));
            }
        }
        let class = c.u8()?;
        let contiguous = |bytes: &[u8]| -> R<Vec<u8>> {
            bytes
                .get(..total)
                .map(<[u8]>::to_vec)
                .ok_or_else(|| format!("the data holds {} bytes, {total} needed", bytes.len()))
        };
        match class {
            0 => {
                let size = c.u16()? as usize;
                contiguous(c.take(size)?)
            }
            1 => {
                let addr = self.offset(&mut c)?;
                let size = self.length(&mut c)?;
                if addr == UNDEFINED {
                    // Never written: h5py's fill value is zero.
                    return Ok(vec![0; total]);
                }
                contiguous(self.slice(addr, size.min(total as u64))?)
            }
            2 => {
                let (chunk, index) = if version == 3 {
                    let dims = c.u8()? as usize;
                    let addr = self.offset(&mut c)?;
                    let chunk: Vec<u64> = (0..dims)
                        .map(|_| c.u32().map(u64::from))
                        .collect::<R<_>>()?;
                    (chunk, ChunkIndex::BTree(addr))
                } else {
                    let flags = c.u8()?;
                    let dims = c.u8()? as usize;
                    let enc = c.u8()? as usize;
                    let chunk: Vec<u64> = (0..dims).map(|_| c.uint(enc)).collect::<R<_>>()?;
                    let index = match c.u8()? {
                        1 => {
                            let (size, mask) = if flags & 2 != 0 {
                                (Some(self.length(&mut c)?), c.u32()?)
                            } else {
                                (None, 0)
                            };
                            ChunkIndex::Single(self.offset(&mut c)?, size, mask)
                        }
                        2 => ChunkIndex::Implicit(self.offset(&mut c)?),
                        3 => return Err(unsupported_index("fixed array")),
                        4 => return Err(unsupported_index("extensible array")),
                        5 => return Err(unsupported_index("version 2 B-tree")),
                        t => return Err(format!("unknown chunk index type {t}")),
                    };
                    (chunk, index)
                };
                self.chunked(shape, element, &chunk, filters, index, total, visits)
            }
            3 => Err("virtual datasets are not supported".into()),
            k => Err(format!("unknown data layout class {k}")),
        }
    }

    /// Assembles a chunked dataset (spec §IV.A.2.i, chunked storage; §III.A.1 node type 1).
    #[allow(clippy::too_many_arguments)]
    fn chunked(
        &self,
        shape: &[usize],
        element: Element,
        chunk_dims: &[u64],
        filters: &[Filter],
        index: ChunkIndex,
        total: usize,
        visits: &mut usize,
    ) -> R<Vec<u8>> {
        // The layout's last "dimension" is the element size.
        let rank = shape.len();
        if chunk_dims.len() != rank + 1 || chunk_dims[..rank].contains(&0) {
            return Err(format!(
                "chunk dimensions {chunk_dims:?} do not fit the shape {shape:?}"
            ));
        }
        let chunk: Vec<usize> = chunk_dims[..rank].iter().map(|&d| d as usize).collect();
        let chunk_bytes = chunk
            .iter()
            .try_fold(element.size, |a, &d| a.checked_mul(d))
            .filter(|&b| b <= MAX_HDF5_BYTES)
            .ok_or_else(|| format!("chunks of {chunk:?} elements are too large"))?;
        let mut out = vec![0u8; total];
        let mut place = |offsets: &[u64], mask: u32, stored: &[u8]| -> R<()> {
            let data = apply_filters(stored, filters, mask, chunk_bytes, element.size)?;
            if data.len() < chunk_bytes {
                return Err(format!(
                    "a chunk holds {} bytes, {chunk_bytes} needed",
                    data.len()
                ));
            }
            copy_chunk(&mut out, shape, &chunk, offsets, &data, element.size)
        };
        match index {
            ChunkIndex::BTree(addr) => {
                if addr != UNDEFINED {
                    let mut found = Vec::new();
                    self.walk_chunk_btree(addr, rank + 1, 0, &mut found, visits)?;
                    for (offsets, size, mask, at) in found {
                        place(&offsets, mask, self.slice(at, size)?)?;
                    }
                }
            }
            ChunkIndex::Single(addr, size, mask) => {
                let size = size.unwrap_or(chunk_bytes as u64);
                place(&vec![0; rank], mask, self.slice(addr, size)?)?;
            }
            ChunkIndex::Implicit(addr) => {
                // Chunks in C order of their grid, unfiltered (spec: implicit index).
                let grid: Vec<usize> = shape
                    .iter()
                    .zip(&chunk)
                    .map(|(&s, &c)| s.div_ceil(c))
                    .collect();
                let n: usize = grid.iter().product();
                for i in 0..n {
                    bump(visits)?;
                    let mut rest = i;
                    let mut offsets = vec![0u64; rank];
                    for d in (0..rank).rev() {
                        offsets[d] = ((rest % grid[d]) * chunk[d]) as u64;
                        rest /= grid[d];
                    }
                    let at = addr
                        .checked_add((i * chunk_bytes) as u64)
                        .ok_or("chunk address overflows")?;
                    place(&offsets, 0, self.slice(at, chunk_bytes as u64)?)?;
                }
            }
        }
        Ok(out)
    }

    /// Collects (offsets, stored size, filter mask, address) of every chunk under a
    /// version 1 B-tree node of type 1 (spec §III.A.1).
    fn walk_chunk_btree(
        &self,
        addr: u64,
        dims: usize,
        depth: usize,
        out: &mut Vec<(Vec<u64>, u64, u32, u64)>,
        visits: &mut usize,
    ) -> R<()> {
        let (mut c, level, entries) = self.btree_node(addr, BTreeKind::Chunk, depth, visits)?;
        for _ in 0..entries {
            let size = c.u32()? as u64;
            let mask = c.u32()?;
            let offsets: Vec<u64> = (0..dims).map(|_| c.uint(8)).collect::<R<_>>()?;
            let child = self.offset(&mut c)?;
            if level > 0 {
                self.walk_chunk_btree(child, dims, depth + 1, out, visits)?;
            } else {
                bump(visits)?;
                out.push((offsets[..dims - 1].to_vec(), size, mask, child));
            }
        }
        Ok(())
    }
}

/// The two kinds of version 1 B-tree node (their type byte).
#[derive(Clone, Copy)]
enum BTreeKind {
    /// Type 0: a group's symbol table nodes.
    Group = 0,
    /// Type 1: a dataset's raw data chunks.
    Chunk = 1,
}

impl BTreeKind {
    fn name(self) -> &'static str {
        match self {
            BTreeKind::Group => "group",
            BTreeKind::Chunk => "chunk",
        }
    }
}

/// Where a chunked dataset's chunks are listed.
enum ChunkIndex {
    /// A version 1 B-tree at this address (layout message version 3).
    BTree(u64),
    /// One chunk at this address, its filtered size and filter mask when filtered.
    Single(u64, Option<u64>, u32),
    /// Unfiltered chunks back to back from this address.
    Implicit(u64),
}

fn unsupported_index(name: &str) -> String {
    format!(
        "the {name} chunk index (HDF5 1.10 format, h5py libver='latest') is not supported; write the file with h5py's default libver, or without chunks"
    )
}

fn check_sizes(offset: usize, length: usize) -> R<()> {
    if ![2, 4, 8].contains(&offset) || ![2, 4, 8].contains(&length) {
        return Err(format!(
            "offset size {offset} / length size {length} bytes are not valid (2, 4 or 8)"
        ));
    }
    Ok(())
}

fn bump(visits: &mut usize) -> R<()> {
    *visits += 1;
    if *visits > MAX_NODES {
        return Err("the file's structures link into a loop or are implausibly many".into());
    }
    Ok(())
}

/// The dataspace message's dimensions (spec §IV.A.2.b, versions 1 and 2).
fn dataspace(body: &[u8]) -> R<Vec<usize>> {
    let mut c = Cursor::new(body);
    let version = c.u8()?;
    let rank = c.u8()? as usize;
    c.u8()?; // flags
    match version {
        1 => c.skip(5)?,
        2 => {
            if c.u8()? == 2 {
                return Err("the dataset has a null dataspace (no data)".into());
            }
        }
        v => return Err(format!("dataspace message version {v} is not supported")),
    }
    (0..rank)
        .map(|_| {
            let d = c.uint(8)?;
            usize::try_from(d).map_err(|_| format!("dimension {d} is too large"))
        })
        .collect()
}

/// The datatype message (spec §IV.A.2.d): fixed-point (class 0) or IEEE floating point
/// (class 1).
fn datatype(body: &[u8]) -> R<Element> {
    let mut c = Cursor::new(body);
    let class_version = c.u8()?;
    let bits = c.take(3)?;
    let size = c.u32()? as usize;
    let big_endian = bits[0] & 1 != 0;
    let kind = match class_version & 0x0F {
        0 => {
            if bits[0] & 0x08 != 0 {
                ElementKind::Signed
            } else {
                ElementKind::Unsigned
            }
        }
        1 => {
            if bits[0] & 0x40 != 0 {
                return Err("VAX-order floats are not supported".into());
            }
            if size != 4 && size != 8 {
                return Err(format!("{}-bit floats are not supported", size * 8));
            }
            ElementKind::Float
        }
        k => {
            let name = match k {
                2 => "time",
                3 => "string",
                4 => "bit field",
                5 => "opaque",
                6 => "compound",
                7 => "reference",
                8 => "enumerated",
                9 => "variable-length",
                10 => "array",
                _ => "unknown",
            };
            return Err(format!(
                "{name} elements are not supported (float or integer arrays only)"
            ));
        }
    };
    if ![1, 2, 4, 8].contains(&size) {
        return Err(format!("{size}-byte elements are not supported"));
    }
    Ok(Element {
        size,
        big_endian,
        kind,
    })
}

/// The filter pipeline message (spec §IV.A.2.l, versions 1 and 2).
fn filter_pipeline(body: &[u8]) -> R<Vec<Filter>> {
    let mut c = Cursor::new(body);
    let version = c.u8()?;
    let count = c.u8()? as usize;
    if version == 1 {
        c.skip(6)?;
    } else if version != 2 {
        return Err(format!(
            "filter pipeline version {version} is not supported"
        ));
    }
    let mut filters = Vec::with_capacity(count.min(32));
    for _ in 0..count {
        let id = c.u16()?;
        let name_len = if version == 1 || id >= 256 {
            c.u16()? as usize
        } else {
            0
        };
        c.u16()?; // flags (optional or not: either way the chunks need it unless masked)
        let values = c.u16()? as usize;
        if version == 1 {
            c.skip(name_len.next_multiple_of(8))?;
        } else {
            c.skip(name_len)?;
        }
        let client = (0..values).map(|_| c.u32()).collect::<R<Vec<_>>>()?;
        if version == 1 && values % 2 == 1 {
            c.skip(4)?;
        }
        filters.push(Filter { id, client });
    }
    Ok(filters)
}

/// Undoes the filters in reverse order, skipping those the chunk's mask marks
/// (spec §IV.A.2.l; the filters' definitions: H5Zdeflate.c, H5Zshuffle.c, H5Zfletcher32.c).
fn apply_filters(
    stored: &[u8],
    filters: &[Filter],
    mask: u32,
    chunk_bytes: usize,
    element_size: usize,
) -> R<Vec<u8>> {
    let mut data = stored.to_vec();
    for (i, f) in filters.iter().enumerate().rev() {
        if i < 32 && mask & (1 << i) != 0 {
            continue;
        }
        data = match f.id {
            1 => miniz_oxide::inflate::decompress_to_vec_zlib_with_limit(&data, chunk_bytes)
                .map_err(|e| format!("a gzip chunk does not inflate ({:?})", e.status))?,
            2 => {
                let size = f.client.first().map_or(element_size, |&s| s as usize);
                unshuffle(&data, size.max(1))
            }
            3 => {
                let n = data.len().saturating_sub(4);
                data.truncate(n);
                data
            }
            id => {
                let name = match id {
                    4 => "szip",
                    5 => "nbit",
                    6 => "scale-offset",
                    32000 => "lzf",
                    32001 => "blosc",
                    32004 => "lz4",
                    32015 => "zstd",
                    _ => "unknown",
                };
                return Err(format!(
                    "the {name} filter (id {id}) is not supported; use gzip or no compression"
                ));
            }
        };
    }
    Ok(data)
}

/// The shuffle filter's inverse: byte `b` of element `i` was stored at `b·n + i`.
fn unshuffle(data: &[u8], size: usize) -> Vec<u8> {
    let n = data.len() / size;
    let mut out = vec![0u8; data.len()];
    for b in 0..size {
        for i in 0..n {
            out[i * size + b] = data[b * n + i];
        }
    }
    out[n * size..].copy_from_slice(&data[n * size..]);
    out
}

/// Copies the part of one chunk that lies inside the dataset into `out` (C order).
fn copy_chunk(
    out: &mut [u8],
    shape: &[usize],
    chunk: &[usize],
    offsets: &[u64],
    data: &[u8],
    es: usize,
) -> R<()> {
    let rank = shape.len();
    if rank == 0 {
        out.copy_from_slice(&data[..out.len()]);
        return Ok(());
    }
    let origin: Vec<usize> = offsets
        .iter()
        .zip(shape)
        .map(|(&o, &s)| usize::try_from(o).ok().filter(|&o| o < s))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("a chunk at {offsets:?} lies outside the shape {shape:?}"))?;
    // Rows along the last dimension: copy each as one run.
    let extent: Vec<usize> = (0..rank)
        .map(|d| chunk[d].min(shape[d] - origin[d]))
        .collect();
    let rows: usize = extent[..rank - 1].iter().product();
    let run = extent[rank - 1] * es;
    let mut idx = vec![0usize; rank - 1];
    for _ in 0..rows {
        let (mut src, mut dst) = (0usize, 0usize);
        for d in 0..rank - 1 {
            src = src * chunk[d] + idx[d];
            dst = dst * shape[d] + origin[d] + idx[d];
        }
        src = src * chunk[rank - 1] * es;
        dst = (dst * shape[rank - 1] + origin[rank - 1]) * es;
        out[dst..dst + run].copy_from_slice(&data[src..src + run]);
        for d in (0..rank - 1).rev() {
            idx[d] += 1;
            if idx[d] < extent[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    Ok(())
}

/// Converts element bytes to f32 (doubles and wide integers rounded).
fn decode_elements(raw: &[u8], e: Element) -> Vec<f32> {
    raw.chunks_exact(e.size)
        .map(|b| {
            let mut le = [0u8; 8];
            le[..e.size].copy_from_slice(b);
            if e.big_endian {
                le[..e.size].reverse();
            }
            let bits = u64::from_le_bytes(le);
            match (e.kind, e.size) {
                (ElementKind::Float, 4) => f32::from_bits(bits as u32),
                (ElementKind::Float, _) => f64::from_bits(bits) as f32,
                (ElementKind::Unsigned, _) => bits as f32,
                (ElementKind::Signed, n) => {
                    let shift = 64 - 8 * n as u32;
                    (((bits << shift) as i64) >> shift) as f32
                }
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unshuffle_inverts_the_byte_transpose() {
        // Two 4-byte elements [1 2 3 4], [5 6 7 8] shuffled to 1 5 2 6 3 7 4 8, plus a tail.
        let shuffled = [1, 5, 2, 6, 3, 7, 4, 8, 9];
        assert_eq!(unshuffle(&shuffled, 4), vec![1, 2, 3, 4, 5, 6, 7, 8, 9]);
    }

    #[test]
    fn signed_integers_extend_their_sign() {
        let e = Element {
            size: 2,
            big_endian: true,
            kind: ElementKind::Signed,
        };
        assert_eq!(
            decode_elements(&[0xFF, 0xFE, 0x00, 0x07], e),
            vec![-2.0, 7.0]
        );
    }

    #[test]
    fn an_edge_chunk_is_clipped_to_the_shape() {
        // Shape (3, 3), chunks (2, 2): the chunk at (2, 2) contributes only its top-left.
        let mut out = vec![0u8; 9];
        let data = [1u8, 2, 3, 4];
        copy_chunk(&mut out, &[3, 3], &[2, 2], &[2, 2], &data, 1).unwrap();
        assert_eq!(out, vec![0, 0, 0, 0, 0, 0, 0, 0, 1]);
        copy_chunk(&mut out, &[3, 3], &[2, 2], &[0, 2], &data, 1).unwrap();
        assert_eq!(out, vec![0, 0, 1, 0, 0, 3, 0, 0, 1]);
        assert!(copy_chunk(&mut out, &[3, 3], &[2, 2], &[4, 0], &data, 1).is_err());
    }
}
