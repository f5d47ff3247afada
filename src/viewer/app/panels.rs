//! The egui side panel and the keyboard shortcuts.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use super::App;
use crate::render::MAX_LEVELS;
use crate::viewer::{KernelChoice, RenderPath};

/// Room the opacity slider leaves for its value and label, in points.
const OPACITY_LABEL: f32 = 100.0;

impl App {
    pub(super) fn keys(&mut self, ui: &mut egui::Ui) {
        if ui.ctx().text_edit_focused() {
            return;
        }
        use egui::Key as K;
        // Every press in order (several may come in one late frame; key repeats count).
        let pressed: Vec<K> = ui.input(|i| {
            i.events
                .iter()
                .filter_map(|e| match *e {
                    egui::Event::Key {
                        key, pressed: true, ..
                    } => Some(key),
                    _ => None,
                })
                .collect()
        });
        let range = self.value_range();
        for k in pressed {
            match k {
                K::Q | K::Escape => self.quit = true,
                K::R => {
                    if let Some(v) = &mut self.view {
                        v.reset();
                    }
                }
                K::P => {
                    if let Some(v) = &mut self.view {
                        v.toggle_projection();
                    }
                }
                K::S => self.screenshot = true,
                K::C => self.colors.cycle(),
                K::M => self.colors.cycle_map(),
                K::A => self.axes = !self.axes,
                K::E => self.start_export(),
                K::O => self.show_browser(),
                K::Plus | K::Equals | K::Minus | K::PageUp | K::PageDown => {
                    // 1% of the value range, 10% with Page Up / Page Down.
                    let big = matches!(k, K::PageUp | K::PageDown);
                    let step = (range[1] - range[0]) * if big { 0.1 } else { 0.01 };
                    let sign = if matches!(k, K::Minus | K::PageDown) {
                        -1.0
                    } else {
                        1.0
                    };
                    if let Some(l) = self.levels.get_mut(self.selected) {
                        l.value = (l.value + sign * step).clamp(range[0], range[1]);
                    }
                }
                K::Num1 | K::Num2 | K::Num3 | K::Num4 => {
                    let i = match k {
                        K::Num1 => 0,
                        K::Num2 => 1,
                        K::Num3 => 2,
                        _ => 3,
                    };
                    if i < self.levels.len() {
                        self.selected = i;
                    }
                }
                _ => {}
            }
        }
    }

    pub(super) fn value_range(&self) -> [f64; 2] {
        self.loaded.as_ref().map_or([0.0, 1.0], |l| {
            let [lo, hi] = l.bt.value_range();
            if hi > lo {
                [lo as f64, hi as f64]
            } else {
                [lo as f64, lo as f64 + 1.0]
            }
        })
    }

    pub(super) fn side_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("btvol view");
        ui.label(self.source.name());
        if let Some(l) = &self.loaded {
            let d = l.bt.dims().cubes;
            ui.label(format!(
                "{} x {} x {} cubes (refinement {}), {:.1} MB",
                d[0],
                d[1],
                d[2],
                l.bt.refinement(),
                l.bt.memory_bytes() as f64 / 1e6
            ));
        }
        ui.separator();

        // Kernel and re-convolution.
        let can_convolve = self.loaded.as_ref().is_some_and(|l| l.volume.is_some());
        let mut choice = self.loading.unwrap_or(self.kernel);
        ui.add_enabled_ui(can_convolve && self.loading.is_none(), |ui| {
            egui::ComboBox::from_label("kernel")
                .selected_text(if can_convolve || self.loaded.is_none() {
                    choice.label().to_string()
                } else {
                    self.loaded
                        .as_ref()
                        .map_or(String::new(), |l| l.kernel.clone())
                })
                .show_ui(ui, |ui| {
                    for k in KernelChoice::all() {
                        ui.selectable_value(&mut choice, k, k.label());
                    }
                });
        });
        if choice != self.kernel && self.loading.is_none() {
            self.start_convolution(choice);
        }
        if let Some(k) = self.loading {
            let p = f64::from_bits(self.progress.load(Ordering::Relaxed));
            let what = match &self.actions.opening {
                Some(src) => format!("opening {}", src.name()),
                None => format!("convolving ({})", k.label()),
            };
            ui.add(
                egui::ProgressBar::new(p as f32)
                    .text(what)
                    .show_percentage(),
            );
        }
        ui.separator();

        // Iso levels.
        let range = self.value_range();
        ui.label("iso levels (+/- and PgUp/PgDn move the selected one, 1-4 select)");
        let mut remove = None;
        let n = self.levels.len();
        for (i, l) in self.levels.iter_mut().enumerate() {
            ui.horizontal(|ui| {
                ui.radio_value(&mut self.selected, i, format!("{}", i + 1));
                ui.add(egui::Slider::new(&mut l.value, range[0]..=range[1]));
            });
            ui.horizontal(|ui| {
                // The renderer writes colours as sRGB bytes: the swatch shows those bytes
                // (egui's `rgb` picker would take them as linear). Written back only
                // when edited.
                let mut c = crate::viewer::color_to_srgb8(l.color);
                if ui.color_edit_button_srgb(&mut c).changed() {
                    l.color = crate::viewer::srgb8_to_color(c);
                }
                // Before the slider, which takes the width left: never clipped by the
                // panel's edge.
                if n > 1 && ui.small_button("x").on_hover_text("remove").clicked() {
                    remove = Some(i);
                }
                ui.spacing_mut().slider_width = (ui.available_width() - OPACITY_LABEL).max(40.0);
                ui.add(egui::Slider::new(&mut l.opacity, 0.0..=1.0).text("opacity"));
            });
        }
        if let Some(i) = remove {
            self.levels.remove(i);
            self.selected = self.selected.min(self.levels.len().saturating_sub(1));
        }
        if !self.levels.is_empty()
            && self.levels.len() < MAX_LEVELS
            && ui
                .button("add level")
                .on_hover_text("a see-through surface outside the others")
                .clicked()
        {
            if let Some(l) = &self.loaded {
                self.levels
                    .push(crate::viewer::added_level(&l.bt, &self.levels, range));
                self.selected = self.levels.len() - 1;
            }
        }
        ui.separator();

        // View.
        ui.horizontal(|ui| {
            if let Some(v) = &mut self.view {
                let mut persp = v.is_perspective();
                if ui.checkbox(&mut persp, "perspective (P)").changed() {
                    v.toggle_projection();
                }
                if ui.button("reset (R)").clicked() {
                    v.reset();
                }
            }
            if ui.button("PNG (S)").clicked() {
                self.screenshot = true;
            }
        });
        ui.checkbox(&mut self.axes, "orientation axes (A)");
        ui.separator();
        self.actions_panel(ui);
        ui.separator();

        // Figures.
        let path = match self.path {
            Some(RenderPath::Gpu) => format!("GPU: {}", self.adapter),
            Some(RenderPath::Cpu) => "CPU ray tracer".to_string(),
            None => "-".to_string(),
        };
        ui.label(path);
        if let Some(f) = &self.figures {
            ui.label(format!(
                "frame {:.1} ms ({}), coarse {:.1} ms",
                self.last_full_ms,
                if f.full { "full" } else { "1/4 res" },
                self.coarse_ms
            ));
            ui.label(format!("input to image {:.1} ms", f.latency_ms));
            ui.label(format!(
                "tets drawn {} of {} ({:.1}% culled)",
                f.tets,
                f.total_tets,
                100.0 * f.culled()
            ));
        }
        if self.status_error {
            ui.colored_label(egui::Color32::from_rgb(255, 110, 110), &self.status);
        } else if !self.status.is_empty() {
            ui.label(&self.status);
        }
        ui.separator();
        ui.small(
            "left drag orbit, right/middle drag pan, wheel zoom; R reset, P projection, S PNG, \
             C colouring, M map, A axes, E export, O open (or drop a file), Q/Esc quit",
        );
    }
}

pub(super) fn color32(c: [f32; 4]) -> egui::Color32 {
    let b = |v: f32| (v * 255.0).round().clamp(0.0, 255.0) as u8;
    egui::Color32::from_rgba_premultiplied(b(c[0]), b(c[1]), b(c[2]), b(c[3]))
}

/// egui's default fonts (Ubuntu Light, Hack, the egui icons) from epaint_default_fonts.
pub(super) fn fonts() -> egui::FontDefinitions {
    use egui::{FontData, FontFamily, FontTweak};
    let mut f = egui::FontDefinitions::empty();
    let mut add = |name: &str, data: FontData| {
        f.font_data.insert(name.to_owned(), Arc::new(data));
    };
    add(
        "Hack",
        FontData::from_static(epaint_default_fonts::HACK_REGULAR),
    );
    add(
        "Ubuntu-Light",
        FontData::from_static(epaint_default_fonts::UBUNTU_LIGHT),
    );
    add(
        "egui-icons",
        FontData::from_static(epaint_default_fonts::EGUI_ICONS).tweak(FontTweak {
            scale: 0.9,
            ..Default::default()
        }),
    );
    let fam = |names: &[&str]| names.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
    f.families.insert(
        FontFamily::Monospace,
        fam(&["Hack", "Ubuntu-Light", "egui-icons"]),
    );
    f.families.insert(
        FontFamily::Proportional,
        fam(&["Ubuntu-Light", "egui-icons"]),
    );
    f
}
