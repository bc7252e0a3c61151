//! Invariant: a `#[repr(C)]` record published by one process over iceoryx2 shared memory reaches
//! a subscriber in another process complete, intact and in order, under backpressure (the
//! subscriber buffer is far smaller than the stream), in a run prefix of its own.
//!
//! The test re-runs its own binary as the publishing process: the child is the `#[ignore]`d test
//! `child_publisher`, selected with `--exact --ignored` and told the prefix through the
//! environment. A watchdog kills the child if the test fails to finish.
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use pour_common::iox::{self, RunPrefix};

const RECORDS: u64 = 5_000;
const PREFIX_VAR: &str = "POUR_TEST_IOX_PREFIX";

#[test]
fn records_cross_processes_complete_and_in_order() {
    let prefix = RunPrefix::unique("xproc");
    let node = iox::node(&prefix, "subscriber").expect("node");
    let service = iox::probe_service(&node, "xproc").expect("service");
    let receiver = service.receiver().expect("receiver");

    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_publisher", "--ignored", "--nocapture"])
        .env(PREFIX_VAR, prefix.as_str())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn the publishing process");

    let result = receiver.receive(RECORDS, Duration::from_secs(60));
    if result.is_ok() {
        receiver.acknowledge().expect("ack");
    }
    // Watchdog: the child gets a bounded time to exit after the ack, then is killed.
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break Some(status);
        }
        if Instant::now() > deadline {
            child.kill().ok();
            child.wait().ok();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let report = result.expect("receive the whole stream");
    let status = status.expect("the publishing process did not exit within 30 s of the ack");
    assert!(status.success(), "publisher failed: {status}");

    assert_eq!(report.received, RECORDS);
    assert_eq!(report.intact, RECORDS, "corrupted records");
    assert_eq!(report.in_order, RECORDS, "lost or reordered records");
    assert_eq!(
        report.senders,
        vec![child.id()],
        "records from another process"
    );
    assert_ne!(child.id(), std::process::id());

    drop((receiver, service, node));
    prefix.remove_leftovers().expect("clean /dev/shm");
}

#[test]
#[ignore = "the publishing process of records_cross_processes_complete_and_in_order"]
fn child_publisher() {
    let prefix = RunPrefix::new(&std::env::var(PREFIX_VAR).expect(PREFIX_VAR)).unwrap();
    let node = iox::node(&prefix, "publisher").expect("node");
    let service = iox::probe_service(&node, "xproc").expect("service");
    let sender = service.sender().expect("sender");
    assert_eq!(sender.send_sequence(RECORDS).expect("send"), RECORDS);
    sender
        .wait_for_ack(Duration::from_secs(60))
        .expect("the subscriber acknowledges");
}
