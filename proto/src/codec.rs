//! The codec of every generated client and server: prost messages, decoded from one
//! contiguous slice.
//!
//! tonic's prost codec decodes straight from its receive buffer, reading every varint and
//! field through the `Buf` of a `BytesMut`; on a large message (a `Plan` answer carries
//! thousands of grown-obstacle vertices) that indirection is most of the decoding time. A
//! gRPC message is one contiguous `BytesMut` already, so taking it as `Bytes` is free
//! (`copy_to_bytes` splits it off) and prost then decodes from a plain `&[u8]`. Encoding is
//! tonic's prost encoder. Malformed input is INTERNAL, as tonic's codec answers.

use std::marker::PhantomData;

use bytes::Buf;
use prost::Message;
use tonic::Status;
use tonic::codec::{BufferSettings, DecodeBuf, Decoder};
use tonic_prost::ProstEncoder;

/// A [`tonic::codec::Codec`] of prost messages `T` (sent) and `U` (received).
#[derive(Debug, Clone, Copy)]
pub struct Codec<T, U>(PhantomData<(T, U)>);

impl<T, U> Default for Codec<T, U> {
    fn default() -> Self {
        Self(PhantomData)
    }
}

impl<T, U> tonic::codec::Codec for Codec<T, U>
where
    T: Message + Send + 'static,
    U: Message + Default + Send + 'static,
{
    type Encode = T;
    type Decode = U;
    type Encoder = ProstEncoder<T>;
    type Decoder = SliceDecoder<U>;

    fn encoder(&mut self) -> Self::Encoder {
        ProstEncoder::default()
    }

    fn decoder(&mut self) -> Self::Decoder {
        SliceDecoder(PhantomData)
    }
}

/// Decodes a `U` from the message's bytes as one slice.
#[derive(Debug, Clone, Copy)]
pub struct SliceDecoder<U>(PhantomData<U>);

impl<U: Message + Default> Decoder for SliceDecoder<U> {
    type Item = U;
    type Error = Status;

    fn decode(&mut self, buf: &mut DecodeBuf<'_>) -> Result<Option<U>, Status> {
        let bytes = buf.copy_to_bytes(buf.remaining());
        U::decode(bytes.as_ref())
            .map(Some)
            .map_err(|e| Status::internal(e.to_string()))
    }

    fn buffer_settings(&self) -> BufferSettings {
        BufferSettings::default()
    }
}
