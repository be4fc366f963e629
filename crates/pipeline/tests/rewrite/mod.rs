//! Rewrites an MCAP's messages into a new file, each through a closure that may change it or
//! add messages beside it: test inputs made from the shipped samples.

use std::collections::BTreeMap;
use std::path::Path;

/// One message to write: its channel (an input channel's new id, or one the closure added),
/// sequence, log time, publish time and bytes.
pub struct Out {
    pub channel: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// Writes `input`'s messages to `output` with `opts`; `extra` adds channels first (topic,
/// message encoding) and gets their ids; `each(index, message, its new channel id, extra
/// ids)` returns the messages written in its place.
pub fn rewrite(
    input: &Path,
    output: &Path,
    opts: mcap::WriteOptions,
    extra: &[(&str, &str)],
    mut each: impl FnMut(usize, &mcap::Message, u16, &[u16]) -> Vec<Out>,
) {
    let bytes = std::fs::read(input).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(output).unwrap());
    let mut w = opts.create(file).unwrap();
    let added: Vec<u16> = extra
        .iter()
        .map(|(topic, encoding)| w.add_channel(0, topic, encoding, &BTreeMap::new()).unwrap())
        .collect();
    let mut channels = BTreeMap::new();
    for (k, m) in mcap::MessageStream::new(&bytes).unwrap().enumerate() {
        let m = m.unwrap();
        let c = &m.channel;
        let id = *channels.entry(c.id).or_insert_with(|| {
            let schema = c
                .schema
                .as_ref()
                .map_or(0, |s| w.add_schema(&s.name, &s.encoding, &s.data).unwrap());
            w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                .unwrap()
        });
        for o in each(k, &m, id, &added) {
            let header = mcap::records::MessageHeader {
                channel_id: o.channel,
                sequence: o.sequence,
                log_time: o.log_time,
                publish_time: o.publish_time,
            };
            w.write_to_known_channel(&header, &o.data).unwrap();
        }
    }
    w.finish().unwrap();
}

/// `m` unchanged, on channel `id`.
pub fn same(m: &mcap::Message, id: u16) -> Out {
    Out {
        channel: id,
        sequence: m.sequence,
        log_time: m.log_time,
        publish_time: m.publish_time,
        data: m.data.to_vec(),
    }
}
