//! Invariant: an MCAP file written with our settings (zstd chunks, one compression thread, a
//! JSON-schema channel, metadata) reads back message for message, byte-identical, and its
//! summary agrees with what was written.
use pour_replay::selfcheck::round_trip;

#[test]
fn every_message_reads_back_identical_and_the_summary_agrees() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("round_trip.mcap");
    let report = round_trip(&path, 3_000).expect("write and read");
    assert_eq!(report.written, 3_000);
    assert_eq!(report.read, 3_000);
    assert_eq!(report.identical, 3_000);
    assert_eq!(report.summary_messages, 3_000);
    assert!(
        report.chunks > 1,
        "expected several 4 KiB chunks: {report:?}"
    );
    assert_eq!(report.zstd_chunks, report.chunks);
    assert_eq!(report.metadata_records, 1);
    // The chunks really are compressed: this repetitive JSON shrinks to well under half.
    assert!(
        report.chunk_bytes_compressed * 2 < report.chunk_bytes_uncompressed,
        "{report:?}"
    );
}

#[test]
fn a_missing_directory_is_an_error_not_a_panic() {
    let err = round_trip(std::path::Path::new("/nonexistent/dir/x.mcap"), 1).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/dir/x.mcap"), "{err}");
}
