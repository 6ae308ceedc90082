//! Property tests of the message decoding: no input may panic, hang or allocate without
//! bound (a corrupted length prefix is refused by the decoder's limit).

use ipc_schema::messages::{Command, Hello, Status, Welcome, decode_versioned, peek_version};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn start_up_messages_decode_or_fail_cleanly(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let _ = peek_version(&bytes);
        let _ = decode_versioned::<Hello>(&bytes);
        let _ = decode_versioned::<Welcome>(&bytes);
    }

    #[test]
    fn huge_length_prefixes_are_refused(len in any::<u64>(), tail in proptest::collection::vec(any::<u8>(), 0..64)) {
        // version, then a varint length of the first string or vector
        let mut bytes = 6u32.to_le_bytes().to_vec();
        bytes.push(253);
        bytes.extend(len.to_le_bytes());
        bytes.extend(tail);
        prop_assert!(decode_versioned::<Hello>(&bytes).is_err() || len < 1 << 20);
        let _ = decode_versioned::<Welcome>(&bytes);
    }

    #[test]
    fn header_words_map_or_are_unknown(v in any::<u32>()) {
        let c = Command::from_u32(v);
        prop_assert_eq!(c.is_some(), (1..=7).contains(&v));
        prop_assert_eq!(Status::from_u32(v).is_some(), v <= 2);
    }

    #[test]
    fn state_files_decode_or_fail_cleanly(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.bin");
        let mut b = b"FSISTATE".to_vec();
        b.extend(&bytes);
        std::fs::write(&p, &b).unwrap();
        let _ = ipc_schema::checkpoint::decode_state(&p, "x", 0, false);
        std::fs::write(&p, &bytes).unwrap();
        prop_assert!(ipc_schema::checkpoint::decode_state(&p, "x", 0, false).is_err());
    }
}
