//! Bad skeleton names, animals and files: errors say what is known and where the file is wrong.

use acinonyx_model::{check_animal, skeleton_named, Skeleton};

#[test]
fn an_unknown_animal_for_cheetah_24_names_the_known_ones() {
    let e = check_animal("cheetah-24", "lilly").unwrap_err();
    for w in ["lilly", "jules", "phantom", "acinoset"] {
        assert!(e.contains(w), "`{e}` lacks {w}");
    }
    assert!(check_animal("cheetah-24", "Jules").is_ok());
    assert!(
        check_animal("acinoset", "lily").is_ok(),
        "the acinoset skeleton takes no animal"
    );
    let e = skeleton_named("cheetah-24", Some("lilly"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("animal") && e.contains("jules"), "{e}");
    let e = skeleton_named("cheetah-25", None).unwrap_err().to_string();
    assert!(
        e.contains("cheetah-25") && e.contains("acinoset, cheetah-24"),
        "{e}"
    );
}

#[test]
fn skeleton_files_with_a_bom_and_any_line_endings() {
    let toml = acinonyx_model::acinoset().to_toml();
    let bom = format!("\u{feff}{}", toml.replace('\n', "\r\n"));
    let a = Skeleton::parse(&bom, false, "a.toml").unwrap();
    assert_eq!(a.n_coords(), acinonyx_model::acinoset().n_coords());
    // A JSON syntax error on physical line 3 of a file with lone-CR line ends.
    let e = Skeleton::parse("{\r\"name\": \"x\",\r\"links\": q}", true, "s.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("s.json") && e.contains("line 3"), "{e}");
    // A TOML error on physical line 4 of a CRLF file.
    let e = Skeleton::parse("name = \"x\"\r\n\r\n\r\nlinks = [\r\n", false, "s.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("s.toml") && e.contains("line 4"), "{e}");
}
