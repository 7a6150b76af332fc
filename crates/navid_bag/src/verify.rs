//! `navid bag verify`: every check a reader can make — chunk CRCs (in the scan), the data and
//! summary section CRCs, chunk indexes against the chunks really there, and the statistics'
//! message counts against the messages really there.

use std::collections::BTreeMap;

use crate::reader::{Bag, Damage, MAGIC};

/// Footer record: opcode (1) + length (8) + summary_start (8) + summary_offset_start (8) + crc (4).
const FOOTER_RECORD_LEN: usize = 29;

#[derive(Debug, Clone, Default)]
pub struct VerifyReport {
    pub problems: Vec<Damage>,
    /// Checks that ran and passed, for the user to see what was covered.
    pub passed: Vec<String>,
    pub messages: u64,
}

impl VerifyReport {
    pub fn is_ok(&self) -> bool {
        self.problems.is_empty()
    }
}

pub fn verify(bag: &Bag) -> VerifyReport {
    let buf = bag.bytes();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let report = bag.scan(|ch, _| *counts.entry(ch.id).or_default() += 1);
    let mut out = VerifyReport { problems: report.damage.clone(), messages: report.messages, ..Default::default() };
    if report.damage.is_empty() {
        out.passed.push(format!(
            "{} records framed correctly, {} chunks decompressed with matching CRCs",
            "all", report.chunks
        ));
    }

    if let Some((offset, crc)) = report.data_end {
        if crc == 0 {
            out.passed.push("data section CRC not stored (0): skipped".into());
        } else {
            let computed = crc32fast::hash(&buf[..offset as usize]);
            if computed == crc {
                out.passed.push(format!("data section CRC {crc:08x} matches"));
            } else {
                out.problems.push(Damage {
                    offset,
                    what: format!("data section CRC mismatch: stored {crc:08x}, computed {computed:08x}"),
                });
            }
        }
    }

    if report.has_footer && buf.len() >= MAGIC.len() * 2 + FOOTER_RECORD_LEN {
        let footer_pos = buf.len() - MAGIC.len() - FOOTER_RECORD_LEN;
        let field = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&buf[footer_pos + at..footer_pos + at + 8]);
            u64::from_le_bytes(b)
        };
        let summary_start = field(9) as usize;
        let mut crc_bytes = [0u8; 4];
        crc_bytes.copy_from_slice(&buf[footer_pos + 25..footer_pos + 29]);
        let crc = u32::from_le_bytes(crc_bytes);
        if summary_start == 0 {
            out.passed.push("no summary section".into());
        } else if summary_start > footer_pos {
            out.problems.push(Damage {
                offset: footer_pos as u64,
                what: format!("footer points at a summary at {summary_start}, past the footer"),
            });
        } else if crc != 0 {
            // The CRC covers the summary section and the footer up to its own crc field.
            let computed = crc32fast::hash(&buf[summary_start..footer_pos + 25]);
            if computed == crc {
                out.passed.push(format!("summary section CRC {crc:08x} matches"));
            } else {
                out.problems.push(Damage {
                    offset: summary_start as u64,
                    what: format!("summary section CRC mismatch: stored {crc:08x}, computed {computed:08x}"),
                });
            }
        }
    }

    let mut index_ok = 0;
    for ci in &report.chunk_indexes {
        match report.chunk_offsets.get(&ci.chunk_start_offset) {
            Some(&compressed) if compressed == ci.compressed_size => index_ok += 1,
            Some(&compressed) => out.problems.push(Damage {
                offset: ci.chunk_start_offset,
                what: format!(
                    "chunk index says {} compressed bytes, the chunk there has {compressed}",
                    ci.compressed_size
                ),
            }),
            None => out.problems.push(Damage {
                offset: ci.chunk_start_offset,
                what: "chunk index points at an offset where no intact chunk starts".into(),
            }),
        }
    }
    if !report.chunk_indexes.is_empty() && index_ok == report.chunk_indexes.len() {
        out.passed.push(format!("{index_ok} chunk indexes point at their chunks"));
    }

    if let Some(claimed) = &report.claimed_counts {
        let mut mismatches = 0;
        for (channel, &n) in claimed {
            let actual = counts.get(channel).copied().unwrap_or(0);
            if actual != n {
                mismatches += 1;
                out.problems.push(Damage {
                    offset: 0,
                    what: format!("statistics claim {n} messages on channel {channel}, {actual} are readable"),
                });
            }
        }
        if mismatches == 0 {
            out.passed.push(format!("statistics agree: {} messages", report.messages));
        }
    }
    out
}
