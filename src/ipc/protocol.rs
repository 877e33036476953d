//! Message envelopes of the work protocol and of the published target store.
//!
//! Every message is an iceoryx2 `[u8]` (work) or `[f64]` (store) slice with a
//! fixed `#[repr(C)]` user header. The header layouts never change between
//! protocol versions, so a process of another version can still read the
//! `version` field and be refused with a message naming both versions.

use std::io::{self, Read, Write};

use iceoryx2::prelude::ZeroCopySend;

/// Version of the work and store protocol; bump it on any change of meaning
/// (3: a `Grid` item's points are flat and its answer is their objectives;
/// the `Score` kind).
pub const PROTOCOL_VERSION: u32 = 3;

/// Header of a worker → coordinator request.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("biodyn.ipc.WorkerHeader")]
pub struct WorkerHeader {
    /// Protocol version the worker speaks.
    pub version: u32,
    /// A [`WorkerKind`] as `u32`.
    pub kind: u32,
    /// Process id of the worker.
    pub pid: u32,
    /// Reserved, zero; keeps `item_id` 8-byte aligned.
    pub reserved: u32,
    /// Item the payload answers (`Result`, `Failed`); zero for `Hello`.
    pub item_id: u64,
    /// Length of the payload in bytes; must equal the slice length.
    pub payload_len: u64,
}

/// Header of a coordinator → worker response.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("biodyn.ipc.CoordinatorHeader")]
pub struct CoordinatorHeader {
    /// Protocol version the coordinator speaks.
    pub version: u32,
    /// A [`CoordinatorKind`] as `u32`.
    pub kind: u32,
    /// Item id of an `Item`; zero otherwise.
    pub item_id: u64,
    /// Length of the payload in bytes; must equal the slice length.
    pub payload_len: u64,
}

/// Header of the published target store sample.
///
/// The `[f64]` payload holds the index bytes packed little-endian into
/// `ceil(index_len / 8)` words, followed by `data_len` data values: one
/// sample carries the whole store, so a worker never sees half of one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("biodyn.ipc.StoreHeader")]
pub struct StoreHeader {
    /// Protocol version of the publisher.
    pub version: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Length of the index in bytes.
    pub index_len: u64,
    /// Number of data values after the index words.
    pub data_len: u64,
}

/// What a worker request says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorkerKind {
    /// First request: "I am up and ready"; empty payload.
    Hello = 1,
    /// "Here is the result of `item_id`, give me the next item".
    Result = 2,
    /// "Item `item_id` failed with the UTF-8 message in the payload".
    Failed = 3,
}

/// What a coordinator response says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordinatorKind {
    /// Work on `item_id`; the payload is the job.
    Item = 1,
    /// No more work: exit normally.
    Done = 2,
    /// The worker is not accepted; the payload is the UTF-8 reason.
    Refused = 3,
}

/// A message that does not follow the protocol.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProtocolError {
    /// The other side speaks another protocol version.
    #[error("protocol version mismatch: the peer speaks version {peer}, this process speaks version {ours}")]
    Version {
        /// Version in the message.
        peer: u32,
        /// [`PROTOCOL_VERSION`].
        ours: u32,
    },
    /// The `kind` field holds no known message kind.
    #[error("unknown message kind {0}")]
    Kind(u32),
    /// The header's length disagrees with the payload.
    #[error("header announces {announced} payload bytes but the message holds {actual}")]
    Length {
        /// `payload_len` (or the store's word count) from the header.
        announced: u64,
        /// Length actually received.
        actual: u64,
    },
}

fn check_version(peer: u32) -> Result<(), ProtocolError> {
    if peer == PROTOCOL_VERSION {
        Ok(())
    } else {
        Err(ProtocolError::Version {
            peer,
            ours: PROTOCOL_VERSION,
        })
    }
}

fn check_len(announced: u64, actual: usize) -> Result<(), ProtocolError> {
    if announced == actual as u64 {
        Ok(())
    } else {
        Err(ProtocolError::Length {
            announced,
            actual: actual as u64,
        })
    }
}

impl WorkerHeader {
    /// Header for a message of `kind` about `item_id` with `payload_len` bytes.
    pub fn new(kind: WorkerKind, pid: u32, item_id: u64, payload_len: usize) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            kind: kind as u32,
            pid,
            reserved: 0,
            item_id,
            payload_len: payload_len as u64,
        }
    }

    /// Checks version and length against a received payload and returns the kind.
    pub fn decode(&self, payload: &[u8]) -> Result<WorkerKind, ProtocolError> {
        check_version(self.version)?;
        let kind = match self.kind {
            1 => WorkerKind::Hello,
            2 => WorkerKind::Result,
            3 => WorkerKind::Failed,
            other => return Err(ProtocolError::Kind(other)),
        };
        check_len(self.payload_len, payload.len())?;
        Ok(kind)
    }
}

impl CoordinatorHeader {
    /// Header for a message of `kind` about `item_id` with `payload_len` bytes.
    pub fn new(kind: CoordinatorKind, item_id: u64, payload_len: usize) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            kind: kind as u32,
            item_id,
            payload_len: payload_len as u64,
        }
    }

    /// Checks version and length against a received payload and returns the kind.
    ///
    /// A `Refused` message is decoded whatever its version, so that a worker
    /// of another version still learns why it was refused.
    pub fn decode(&self, payload: &[u8]) -> Result<CoordinatorKind, ProtocolError> {
        let kind = match self.kind {
            1 => CoordinatorKind::Item,
            2 => CoordinatorKind::Done,
            3 => CoordinatorKind::Refused,
            other => return Err(ProtocolError::Kind(other)),
        };
        if kind != CoordinatorKind::Refused {
            check_version(self.version)?;
        }
        check_len(self.payload_len, payload.len())?;
        Ok(kind)
    }
}

/// Number of `f64` words that hold `index_len` packed index bytes.
pub fn index_words(index_len: usize) -> usize {
    index_len.div_ceil(8)
}

impl StoreHeader {
    /// Header of a store with `index_len` index bytes and `data_len` values.
    pub fn new(index_len: usize, data_len: usize) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            reserved: 0,
            index_len: index_len as u64,
            data_len: data_len as u64,
        }
    }

    /// Total payload length in `f64` words.
    pub fn words(&self) -> usize {
        index_words(self.index_len as usize) + self.data_len as usize
    }

    /// Splits a received payload into the unpacked index and the data slice.
    pub fn split<'a>(&self, payload: &'a [f64]) -> Result<(Vec<u8>, &'a [f64]), ProtocolError> {
        check_version(self.version)?;
        check_len(self.words() as u64, payload.len())?;
        let words = index_words(self.index_len as usize);
        let (packed, data) = payload.split_at(words);
        Ok((unpack_index(packed, self.index_len as usize), data))
    }
}

/// Packs index bytes little-endian into `f64` words (zero padded).
///
/// The index travels inside the `[f64]` sample so that the store is one
/// atomic sample; it is small (JSON), so copying it is cheap, while the data
/// stays zero-copy.
pub fn pack_index(index: &[u8]) -> impl Iterator<Item = f64> + '_ {
    index.chunks(8).map(|chunk| {
        let mut word = [0u8; 8];
        word[..chunk.len()].copy_from_slice(chunk);
        f64::from_bits(u64::from_le_bytes(word))
    })
}

fn unpack_index(packed: &[f64], index_len: usize) -> Vec<u8> {
    let mut index: Vec<u8> = packed
        .iter()
        .flat_map(|w| w.to_bits().to_le_bytes())
        .collect();
    index.truncate(index_len);
    index
}

/// Writes a store to a byte stream (the coordinator → publisher pipe):
/// `u64` index length, index bytes, `u64` value count, values, all
/// little-endian.
pub fn write_store(mut out: impl Write, index: &[u8], data: &[f64]) -> io::Result<()> {
    out.write_all(&(index.len() as u64).to_le_bytes())?;
    out.write_all(index)?;
    out.write_all(&(data.len() as u64).to_le_bytes())?;
    // One buffer and one write: value-by-value writes to a pipe cost 10x more.
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    out.write_all(&bytes)?;
    out.flush()
}

/// Reads a store written by [`write_store`].
pub fn read_store(mut input: impl Read) -> io::Result<(Vec<u8>, Vec<f64>)> {
    let index_len = read_len(&mut input, "index length")?;
    let mut index = vec![0u8; index_len];
    input.read_exact(&mut index)?;
    let data_len = read_len(&mut input, "value count")?;
    let mut bytes = vec![0u8; data_len.checked_mul(8).ok_or_else(|| too_large(data_len))?];
    input.read_exact(&mut bytes)?;
    let data = bytes
        .chunks_exact(8)
        .map(|c| {
            let mut word = [0u8; 8];
            word.copy_from_slice(c);
            f64::from_le_bytes(word)
        })
        .collect();
    Ok((index, data))
}

fn read_len(input: &mut impl Read, what: &str) -> io::Result<usize> {
    let mut word = [0u8; 8];
    input
        .read_exact(&mut word)
        .map_err(|e| io::Error::new(e.kind(), format!("store stream: reading the {what}: {e}")))?;
    let len = u64::from_le_bytes(word);
    usize::try_from(len).map_err(|_| too_large(len as usize))
}

fn too_large(len: usize) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidData,
        format!("store stream: length {len} does not fit in memory"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn store_stream_round_trips() {
        let mut buf = Vec::new();
        write_store(&mut buf, b"{\"a\":1}", &[1.0, -0.5, 1e300]).unwrap();
        assert_eq!(buf.len(), 8 + 7 + 8 + 24);
        let (index, data) = read_store(buf.as_slice()).unwrap();
        assert_eq!(index, b"{\"a\":1}");
        assert_eq!(data, [1.0, -0.5, 1e300]);
    }

    #[test]
    fn truncated_store_stream_is_an_error() {
        let mut buf = Vec::new();
        write_store(&mut buf, b"ab", &[1.0, 2.0]).unwrap();
        buf.pop();
        assert_eq!(
            read_store(buf.as_slice()).unwrap_err().kind(),
            io::ErrorKind::UnexpectedEof
        );
    }

    #[test]
    fn index_round_trips_through_words_for_every_padding() {
        for len in 0..20usize {
            let index: Vec<u8> = (0..len as u8).map(|b| b.wrapping_mul(37)).collect();
            let header = StoreHeader::new(len, 3);
            let mut payload: Vec<f64> = pack_index(&index).collect();
            assert_eq!(payload.len(), index_words(len));
            payload.extend([1.5, -2.0, f64::NAN]);
            let (got, data) = header.split(&payload).unwrap();
            assert_eq!(got, index);
            assert_eq!(data.len(), 3);
            assert_eq!(data[1], -2.0);
        }
    }

    #[test]
    fn store_with_wrong_word_count_is_rejected() {
        let header = StoreHeader::new(9, 2);
        let payload = [0.0; 3]; // needs 2 index words + 2 data values
        assert_eq!(
            header.split(&payload).unwrap_err(),
            ProtocolError::Length {
                announced: 4,
                actual: 3
            }
        );
    }

    #[test]
    fn worker_header_of_other_version_names_both_versions() {
        let mut header = WorkerHeader::new(WorkerKind::Hello, 7, 0, 0);
        header.version = PROTOCOL_VERSION + 1;
        let err = header.decode(&[]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains(&format!("version {}", PROTOCOL_VERSION + 1)),
            "{text}"
        );
        assert!(
            text.contains(&format!("version {PROTOCOL_VERSION}")),
            "{text}"
        );
    }

    #[test]
    fn unknown_kind_and_bad_length_are_rejected() {
        let mut header = WorkerHeader::new(WorkerKind::Result, 7, 3, 4);
        assert_eq!(header.decode(&[0; 4]), Ok(WorkerKind::Result));
        assert_eq!(
            header.decode(&[0; 5]),
            Err(ProtocolError::Length {
                announced: 4,
                actual: 5
            })
        );
        header.kind = 99;
        assert_eq!(header.decode(&[0; 4]), Err(ProtocolError::Kind(99)));
    }

    #[test]
    fn refusal_is_readable_across_versions() {
        let mut header = CoordinatorHeader::new(CoordinatorKind::Refused, 0, 2);
        header.version = PROTOCOL_VERSION + 5;
        assert_eq!(header.decode(b"no"), Ok(CoordinatorKind::Refused));
        header.kind = CoordinatorKind::Item as u32;
        assert!(matches!(
            header.decode(b"no"),
            Err(ProtocolError::Version { .. })
        ));
    }
}
