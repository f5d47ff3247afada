//! The viewer's actions beyond the view: colouring by depth or a second array, mesh
//! export, and opening files (the in-app browser and dropped files).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;

use super::worker::{export_mesh, spawn_load, spawn_task};
use super::App;
use crate::error::Result;
use crate::io::Format;
use crate::render::NamedColorMap;
use crate::viewer::{read_color_array, ColorKind, Coloring, ViewerSource};
use crate::volume::SampledVolume;

/// A second volume and its value range.
type Array = (Arc<SampledVolume>, [f64; 2]);

/// The colouring state.
pub(super) struct Colors {
    pub(super) kind: ColorKind,
    pub(super) map: NamedColorMap,
    /// The second volume, once read, with its file name.
    pub(super) array: Option<(Array, String)>,
    /// The second volume's file as the side panel edits it.
    pub(super) file: String,
    /// The file to read (set on Enter or leaving the field; cleared when it fails).
    requested: String,
    /// Counts the arrays read (part of the image's key).
    pub(super) generation: u64,
    reading: Option<(Receiver<Result<Array>>, String)>,
    /// The map's range in the image shown.
    pub(super) range: Option<[f64; 2]>,
}

/// The export and open state.
pub(super) struct Actions {
    /// The path the export writes (edited in the side panel).
    pub(super) export_path: String,
    /// Whether `export_path` follows the levels (not edited by the user).
    pub(super) export_auto: bool,
    export_rx: Option<Receiver<Result<(PathBuf, usize)>>>,
    pub(super) export_progress: Arc<AtomicU64>,
    /// An export asked for before the volume was there.
    export_wanted: bool,
    /// The file browser, when open.
    pub(super) browser: Option<Browser>,
    /// The source being opened (replaces the shown one once loaded).
    pub(super) opening: Option<ViewerSource>,
}

impl Actions {
    pub(super) fn new(export_path: Option<&Path>) -> Self {
        Self {
            export_path: export_path.map_or(String::new(), |p| p.display().to_string()),
            export_auto: export_path.is_none(),
            export_rx: None,
            export_progress: Arc::new(AtomicU64::new(0)),
            export_wanted: false,
            browser: None,
            opening: None,
        }
    }

    /// True while an export runs.
    pub(super) fn exporting(&self) -> bool {
        self.export_rx.is_some()
    }
}

impl Colors {
    pub(super) fn new(kind: ColorKind, map: NamedColorMap, file: Option<&Path>) -> Self {
        Self {
            kind,
            map,
            array: None,
            file: file.map_or(String::new(), |p| p.display().to_string()),
            requested: file.map_or(String::new(), |p| p.display().to_string()),
            generation: 0,
            reading: None,
            range: None,
        }
    }

    /// The colouring of the next image (None: the levels' colours; an array not yet
    /// read colours nothing).
    pub(super) fn coloring(&self) -> Option<Coloring> {
        match self.kind {
            ColorKind::Levels => None,
            ColorKind::Depth => Some(Coloring {
                map: self.map,
                array: None,
            }),
            ColorKind::Array => self.array.as_ref().map(|(a, _)| Coloring {
                map: self.map,
                array: Some(a.clone()),
            }),
        }
    }

    /// The scalar bar's title.
    pub(super) fn quantity(&self) -> String {
        match (&self.kind, &self.array) {
            (ColorKind::Array, Some((_, name))) => name.clone(),
            _ => "depth".to_string(),
        }
    }

    /// The next colouring of the `C` key: levels, depth, the array (when one is given).
    pub(super) fn cycle(&mut self) {
        let has_array = self.array.is_some() || !self.requested.is_empty();
        self.kind = match self.kind {
            ColorKind::Levels => ColorKind::Depth,
            ColorKind::Depth if has_array => ColorKind::Array,
            _ => ColorKind::Levels,
        };
    }

    /// The next colour map of the `M` key.
    pub(super) fn cycle_map(&mut self) {
        let all = NamedColorMap::all();
        let i = all.iter().position(|m| *m == self.map).unwrap_or(0);
        self.map = all[(i + 1) % all.len()];
    }
}

impl App {
    /// Starts reading the requested second volume when it is not read yet.
    pub(super) fn read_array_if_needed(&mut self) {
        let c = &mut self.colors;
        let file = c.requested.clone();
        let have = c.array.as_ref().map(|(_, n)| n) == Some(&file)
            || c.reading.as_ref().map(|(_, n)| n) == Some(&file);
        if c.kind != ColorKind::Array || file.is_empty() || have {
            return;
        }
        let path = PathBuf::from(&file);
        let rx = spawn_task(
            "read array",
            Arc::new(AtomicU64::new(0)),
            Arc::new(AtomicBool::new(false)),
            self.waker.clone(),
            move |_| read_color_array(&path),
        );
        c.reading = Some((rx, file));
    }

    /// Starts the mesh export of the shown levels to [`Actions::export_path`].
    pub(super) fn start_export(&mut self) {
        let Some(l) = &self.loaded else {
            self.actions.export_wanted = true;
            return;
        };
        if self.actions.exporting() || self.levels.is_empty() {
            return;
        }
        let (bt, isos) = (
            l.bt.clone(),
            self.levels.iter().map(|l| l.value).collect::<Vec<_>>(),
        );
        let path = PathBuf::from(self.actions.export_path.trim());
        self.set_status(format!("exporting {}", path.display()), false);
        self.actions.export_rx = Some(spawn_task(
            "export",
            self.actions.export_progress.clone(),
            Arc::new(AtomicBool::new(false)),
            self.waker.clone(),
            move |p| export_mesh(&bt, &isos, &path, p),
        ));
    }

    /// Opens `path` (a volume or `.btv` file, or a DICOM directory) through the
    /// background load; the shown volume stays until it is loaded.
    pub(super) fn open_file(&mut self, path: PathBuf) {
        let src = ViewerSource::File(path);
        self.set_status(format!("opening {}", src.name()), false);
        self.load_cancel.store(true, Ordering::Relaxed);
        self.load_cancel = Arc::new(AtomicBool::new(false));
        self.loading = Some(self.kernel);
        self.actions.opening = Some(src.clone());
        self.load_rx = Some(spawn_load(
            src,
            self.kernel,
            self.progress.clone(),
            self.load_cancel.clone(),
            self.waker.clone(),
        ));
    }

    /// Takes the finished export and array reads; starts a wanted export.
    pub(super) fn poll_actions(&mut self) {
        if let Some(rx) = &self.actions.export_rx {
            match rx.try_recv() {
                Ok(r) => {
                    self.actions.export_rx = None;
                    match r {
                        Ok((path, n)) => {
                            println!("exported: {} triangles={n}", path.display());
                            self.set_status(
                                format!("wrote {} ({n} triangles)", path.display()),
                                false,
                            );
                        }
                        Err(e) => {
                            eprintln!("btvol view: export failed: {e}");
                            self.set_status(format!("export failed: {e}"), true);
                        }
                    }
                }
                Err(mpsc::TryRecvError::Empty) => {}
                Err(mpsc::TryRecvError::Disconnected) => self.actions.export_rx = None,
            }
        }
        if self.actions.export_wanted && self.loaded.is_some() {
            self.actions.export_wanted = false;
            self.start_export();
        }
        if let Some((rx, name)) = &self.colors.reading {
            match rx.try_recv() {
                Ok(r) => {
                    let name = name.clone();
                    self.colors.reading = None;
                    match r {
                        Ok(a) => {
                            eprintln!(
                                "btvol view: colouring array {name} read, values [{}, {}]",
                                a.1[0], a.1[1]
                            );
                            self.colors.array = Some((a, name));
                            self.colors.generation += 1;
                        }
                        Err(e) => {
                            eprintln!("btvol view: cannot read the colouring array: {e}");
                            self.set_status(format!("cannot read {name}: {e}"), true);
                            self.colors.kind = ColorKind::Levels;
                            self.colors.requested.clear();
                        }
                    }
                }
                Err(mpsc::TryRecvError::Empty) => {}
                Err(mpsc::TryRecvError::Disconnected) => self.colors.reading = None,
            }
        }
    }

    /// The side panel's colouring, export and open controls.
    pub(super) fn actions_panel(&mut self, ui: &mut egui::Ui) {
        let c = &mut self.colors;
        ui.horizontal(|ui| {
            egui::ComboBox::from_id_salt("color by")
                .selected_text(format!("colour: {}", c.kind.name()))
                .show_ui(ui, |ui| {
                    for k in [ColorKind::Levels, ColorKind::Depth, ColorKind::Array] {
                        ui.selectable_value(&mut c.kind, k, k.name());
                    }
                });
            egui::ComboBox::from_id_salt("colormap")
                .selected_text(c.map.name())
                .show_ui(ui, |ui| {
                    for m in NamedColorMap::all() {
                        ui.selectable_value(&mut c.map, m, m.name());
                    }
                });
        });
        if c.kind == ColorKind::Array {
            ui.horizontal(|ui| {
                ui.label("array");
                let r = ui.add(
                    egui::TextEdit::singleline(&mut c.file).hint_text("second volume file, Enter"),
                );
                if r.lost_focus() {
                    c.requested = c.file.trim().to_string();
                }
            });
            if c.reading.is_some() {
                ui.label("reading the array...");
            }
        }
        ui.label("C colouring, M colour map");
        ui.separator();

        // Export.
        ui.label("export mesh (E): .vtp .ply .obj .stl");
        let edit = ui.add(egui::TextEdit::singleline(&mut self.actions.export_path));
        if edit.changed() {
            self.actions.export_auto = false;
        }
        if self.actions.exporting() {
            let p = f64::from_bits(self.actions.export_progress.load(Ordering::Relaxed));
            ui.add(
                egui::ProgressBar::new(p as f32)
                    .text("extracting")
                    .show_percentage(),
            );
        } else if ui.button("Export mesh...").clicked() {
            self.start_export();
        }
        ui.separator();

        // Open.
        if ui.button("Open... (O)").clicked() {
            self.show_browser();
        }
    }

    /// Opens the file browser in the source's folder (else the current one).
    pub(super) fn show_browser(&mut self) {
        if self.actions.browser.is_some() {
            return;
        }
        let dir = match &self.source {
            ViewerSource::File(p) => p.parent().map(Path::to_path_buf),
            _ => None,
        }
        .filter(|d| d.is_dir())
        .or_else(|| std::env::current_dir().ok())
        .unwrap_or_else(|| PathBuf::from("."));
        self.actions.browser = Some(Browser::new(dir));
    }

    /// The file browser window, when open.
    pub(super) fn browser_window(&mut self, ctx: &egui::Context) {
        let Some(b) = &mut self.actions.browser else {
            return;
        };
        let mut open = true;
        let mut chosen = None;
        egui::Window::new("Open a volume")
            .open(&mut open)
            .default_size([420.0, 360.0])
            .show(ctx, |ui| chosen = b.ui(ui));
        if let Some(p) = chosen {
            self.actions.browser = None;
            self.open_file(p);
        } else if !open {
            self.actions.browser = None;
        }
    }
}

/// True for the names of files the viewer reads (volume formats, `.btv`).
#[must_use]
pub(super) fn is_volume_name(p: &Path) -> bool {
    Format::from_path(p).is_some() || p.extension().is_some_and(|e| e.eq_ignore_ascii_case("btv"))
}

/// An in-app file browser: one folder's subfolders and volume files.
pub(super) struct Browser {
    dir: PathBuf,
    path: String,
    /// Names and whether each is a folder (folders first, then by name).
    entries: Vec<(String, bool)>,
    error: Option<String>,
}

impl Browser {
    fn new(dir: PathBuf) -> Self {
        let mut b = Self {
            path: dir.display().to_string(),
            dir,
            entries: Vec::new(),
            error: None,
        };
        b.list();
        b
    }

    fn list(&mut self) {
        self.entries.clear();
        self.error = None;
        match std::fs::read_dir(&self.dir) {
            Ok(rd) => {
                for e in rd.flatten() {
                    let name = e.file_name().to_string_lossy().to_string();
                    let p = e.path();
                    if name.starts_with('.') {
                        continue;
                    }
                    let is_dir = p.is_dir();
                    if is_dir || is_volume_name(&p) {
                        self.entries.push((name, is_dir));
                    }
                }
                self.entries
                    .sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
            }
            Err(e) => self.error = Some(format!("{}: {e}", self.dir.display())),
        }
    }

    fn go(&mut self, dir: PathBuf) {
        self.dir = dir;
        self.path = self.dir.display().to_string();
        self.list();
    }

    /// The browser's contents; returns the path to open when chosen.
    fn ui(&mut self, ui: &mut egui::Ui) -> Option<PathBuf> {
        let mut chosen = None;
        ui.horizontal(|ui| {
            if ui.button("up").clicked() {
                if let Some(p) = self.dir.parent() {
                    self.go(p.to_path_buf());
                }
            }
            let edit = ui.add(egui::TextEdit::singleline(&mut self.path).desired_width(260.0));
            let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
            if ui.button("open").clicked() || enter {
                let p = PathBuf::from(self.path.trim());
                // A folder of no volume format is browsed; anything else (files, DICOM
                // folders) is opened.
                if p.is_dir() && !is_volume_name(&p) && !has_dicom(&p) {
                    self.go(p);
                } else {
                    chosen = Some(p);
                }
            }
        });
        if let Some(e) = &self.error {
            ui.colored_label(egui::Color32::from_rgb(255, 110, 110), e);
        }
        ui.separator();
        let mut go = None;
        egui::ScrollArea::vertical().show(ui, |ui| {
            for (name, is_dir) in &self.entries {
                let p = self.dir.join(name);
                let label = if *is_dir {
                    format!("{name}/")
                } else {
                    name.clone()
                };
                let r = ui.selectable_label(self.path == p.display().to_string(), label);
                if r.double_clicked() && !*is_dir {
                    chosen = Some(p);
                } else if r.clicked() {
                    if *is_dir {
                        go = Some(p);
                    } else {
                        self.path = p.display().to_string();
                    }
                }
            }
            if self.entries.is_empty() && self.error.is_none() {
                ui.label("no folders or volume files here");
            }
        });
        if let Some(d) = go {
            self.go(d);
        }
        chosen
    }
}

/// True when a folder holds `.dcm` files (a DICOM series to open, not browse).
fn has_dicom(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|rd| {
        rd.flatten()
            .any(|e| matches!(Format::from_path(&e.path()), Some(Format::Dicom)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_browser_lists_folders_then_volume_files() {
        let d = tempfile::tempdir().unwrap();
        for f in ["b.nrrd", "a.vti", "notes.txt", "c.btv", ".hidden.nrrd"] {
            std::fs::write(d.path().join(f), b"x").unwrap();
        }
        std::fs::create_dir(d.path().join("sub")).unwrap();
        let b = Browser::new(d.path().to_path_buf());
        let names: Vec<&str> = b.entries.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["sub", "a.vti", "b.nrrd", "c.btv"]);
        assert!(b.entries[0].1 && !b.entries[1].1);
        let missing = Browser::new(d.path().join("nope"));
        assert!(missing.error.is_some() && missing.entries.is_empty());
    }

    #[test]
    fn colouring_cycles_through_the_available_sources() {
        let mut c = Colors::new(ColorKind::Levels, NamedColorMap::Viridis, None);
        c.cycle();
        assert_eq!(c.kind, ColorKind::Depth);
        assert!(c.coloring().is_some_and(|k| k.array.is_none()));
        c.cycle();
        assert_eq!(c.kind, ColorKind::Levels, "no array: back to the levels");
        assert!(c.coloring().is_none());
        let mut c = Colors::new(
            ColorKind::Depth,
            NamedColorMap::Viridis,
            Some(Path::new("x.nrrd")),
        );
        c.cycle();
        assert_eq!(c.kind, ColorKind::Array);
        assert!(c.coloring().is_none(), "nothing until the array is read");
        c.cycle_map();
        assert_eq!(c.map, NamedColorMap::CoolWarm);
        c.cycle_map();
        assert_eq!(c.map, NamedColorMap::Viridis);
    }
}
