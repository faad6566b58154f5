//! A model file's FMUs in-process, through the functions the exported
//! symbols call: the generic binaries compile the file in the FMU's
//! resources (`resources/model.toml`) when instantiated with its GUID, from
//! an FMI 2.0 `file:` URI or an FMI 3.0 path; an edited, broken or missing
//! file is refused with a logged reason; a built-in's GUID never reads the
//! resources. (fmpy learning with packed file FMUs against `mintime learn
//! --model-file` is `fmu/python/tests/test_model_file.py`.)

use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr::null_mut;
use std::sync::{Arc, Mutex};

use mintime_fmu::export3 as ex3;
use mintime_fmu::fmi2::*;
use mintime_fmu::fmi3::*;
use mintime_fmu::learner::LearnerFmu;
use mintime_fmu::model::{Model, ModelInfo, Standard};
use mintime_fmu::plant::PlantFmu;
use mintime_fmu::resources::MODEL_FILE;

static LOG: Mutex<Vec<String>> = Mutex::new(Vec::new());

unsafe extern "C" fn log(
    _env: fmi3InstanceEnvironment,
    _status: fmi3Status,
    _category: fmi3String,
    message: fmi3String,
) {
    let m = unsafe { CStr::from_ptr(message) }
        .to_string_lossy()
        .into_owned();
    LOG.lock().unwrap().push(m);
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh resources folder (its name has a space, which the FMI 2.0 URI
/// escapes) holding `text` as the model file, if any.
fn resources(tag: &str, text: Option<&str>) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mintime fmu {tag} {}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    if let Some(text) = text {
        std::fs::write(dir.join(MODEL_FILE), text).unwrap();
    }
    dir
}

fn van_der_pol() -> String {
    std::fs::read_to_string(repo().join("models/van-der-pol.toml")).unwrap()
}

/// The FMUs `pack --model-file` writes for `text`: plant's, learner's.
fn file_variants(text: &str) -> [ModelInfo; 2] {
    let model = mintime_modelfile::from_text(text, "test.toml").unwrap();
    let text: Arc<str> = text.into();
    [
        PlantFmu::variants_of(model)
            .remove(0)
            .with_model_file(text.clone()),
        LearnerFmu::variants_of(model)
            .remove(0)
            .with_model_file(text),
    ]
}

/// `fmi3InstantiateCoSimulation` of `M` with `token` and `resource_path`;
/// the instance (freed) and what was logged.
fn instantiate3<M: Model>(token: &str, resource_path: Option<&str>) -> (bool, String) {
    let token = CString::new(token).unwrap();
    let path = resource_path.map(|p| CString::new(p).unwrap());
    let from = LOG.lock().unwrap().len();
    let c = unsafe {
        ex3::instantiate_co_simulation::<M>(
            c"file".as_ptr(),
            token.as_ptr(),
            path.as_ref().map_or(core::ptr::null(), |p| p.as_ptr()),
            false,
            false,
            false,
            false,
            core::ptr::null(),
            0,
            null_mut(),
            Some(log),
            None,
        )
    };
    let ok = !c.is_null();
    if ok {
        let init = unsafe { ex3::enter_initialization_mode::<M>(c, false, 0.0, 0.0, false, 0.0) };
        assert_eq!(init, fmi3OK);
        let exit = unsafe {
            ex3::call::<M>(
                c,
                "fmi3ExitInitializationMode",
                mintime_fmu::instance::Instance::exit_initialization_mode,
            )
        };
        assert_eq!(exit, fmi3OK, "{:?}", &LOG.lock().unwrap()[from..]);
        unsafe { mintime_fmu::export::free_instance::<M>(c) };
    }
    let logged = LOG.lock().unwrap()[from..].join("\n");
    (ok, logged)
}

/// `fmi2Instantiate` of `M` with `guid` and the resource location `uri`.
fn instantiate2<M: Model>(guid: &str, uri: &str) -> bool {
    let guid = CString::new(guid).unwrap();
    let uri = CString::new(uri).unwrap();
    let callbacks = fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: null_mut(),
    };
    let c = unsafe {
        mintime_fmu::export::instantiate::<M>(
            c"file".as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            uri.as_ptr(),
            &callbacks,
            0,
            0,
        )
    };
    let ok = !c.is_null();
    if ok {
        unsafe { mintime_fmu::export::free_instance::<M>(c) };
    }
    ok
}

fn uri(dir: &Path) -> String {
    format!("file://{}", dir.display().to_string().replace(' ', "%20"))
}

#[test]
fn a_model_files_fmus_instantiate_from_the_file_in_their_resources() {
    let text = van_der_pol();
    let dir = resources("ok", Some(&text));
    let path3 = format!("{}/", dir.display());
    let [plant, learner] = file_variants(&text);
    assert_eq!(plant.identifier, "VanDerPol");
    assert_eq!(learner.identifier, "VanDerPolLearner");
    let (ok, logged) = instantiate3::<PlantFmu>(&plant.token(Standard::Fmi3), Some(&path3));
    assert!(ok, "{logged}");
    let (ok, logged) = instantiate3::<LearnerFmu>(&learner.token(Standard::Fmi3), Some(&path3));
    assert!(ok, "{logged}");
    assert!(instantiate2::<PlantFmu>(&plant.guid(), &uri(&dir)));
    assert!(instantiate2::<LearnerFmu>(&learner.guid(), &uri(&dir)));
    // The file's GUID is not a built-in's, and the plant's is not the
    // learner's.
    for builtin in PlantFmu::variants().iter().chain(&LearnerFmu::variants()) {
        assert_ne!(builtin.guid(), plant.guid());
        assert_ne!(builtin.guid(), learner.guid());
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn an_edited_missing_or_broken_file_is_refused_with_the_reason() {
    let text = van_der_pol();
    let [plant, _] = file_variants(&text);
    let token = plant.token(Standard::Fmi3);
    // No resource location, or a folder without the file.
    let (ok, logged) = instantiate3::<PlantFmu>(&token, None);
    assert!(!ok);
    assert!(logged.contains("does not match"), "{logged}");
    let empty = resources("empty", None);
    let (ok, _) = instantiate3::<PlantFmu>(&token, Some(&empty.display().to_string()));
    assert!(!ok);
    // One value changed after packing: another GUID.
    let edited = resources(
        "edited",
        Some(&text.replace("nominal = 1.0", "nominal = 1.5")),
    );
    assert_ne!(
        text,
        std::fs::read_to_string(edited.join(MODEL_FILE)).unwrap()
    );
    let (ok, logged) = instantiate3::<PlantFmu>(&token, Some(&edited.display().to_string()));
    assert!(!ok);
    assert!(logged.contains("changed after packing"), "{logged}");
    // A broken file: its location, in the log.
    let broken = resources(
        "broken",
        Some(&text.replace("[dynamics]", "[dynamics]\nf = [")),
    );
    let (ok, logged) = instantiate3::<PlantFmu>(&token, Some(&broken.display().to_string()));
    assert!(!ok);
    assert!(
        logged.contains(&format!("{MODEL_FILE}:"))
            && logged.contains("fmi3InstantiateCoSimulation"),
        "{logged}"
    );
    for dir in [empty, edited, broken] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[test]
fn a_builtin_guid_never_reads_the_resources() {
    let broken = resources("builtin", Some("this is not a model file"));
    let acrobot = PlantFmu::info();
    let (ok, logged) = instantiate3::<PlantFmu>(
        &acrobot.token(Standard::Fmi3),
        Some(&broken.display().to_string()),
    );
    assert!(ok, "{logged}");
    assert!(instantiate2::<PlantFmu>(&acrobot.guid(), &uri(&broken)));
    let _ = std::fs::remove_dir_all(broken);
}
