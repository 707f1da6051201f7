//! The viewer's layout for readerlab recordings (a Rerun blueprint stored with the recording):
//! the scene beside the agent's signals, and for training the curves grouped as the paper plots
//! them (returns, success, the priority figure, losses). Without it the viewer guesses one view
//! per entity, which puts a return of 100 and a priority of 0.01 on one axis.

use rerun::RecordingStream;
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal, SelectionPanel, Spatial2DView, Spatial3DView, TextDocumentView, TimePanel,
    TimeSeriesView, Vertical,
};

use readerlab_run::metrics::Metric;

use crate::paths::{RUN_INFO, episodes, signals, timeline, train};

/// What a recording holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A training run: curves, learning steps, scenes of some episodes.
    Training,
    /// Whole episodes one after another: rollouts, evaluations, replays.
    Episodes,
}

/// The training curves of metrics.csv columns, by [`Metric`]; evaluated at compile time, so a
/// column without a curve does not build.
macro_rules! curves {
    ($($metric:ident),*) => { &[$(const { train(Metric::$metric) }),*] };
}

fn series(name: &str, contents: &[&str]) -> ContainerLike {
    TimeSeriesView::new(name).with_contents(contents.iter().map(|c| format!("+ {c}"))).into()
}

/// The scene and the signals of recorded frames.
fn frames(scene: ContainerLike) -> ContainerLike {
    Vertical::new([
        scene,
        series("observation", &[signals::OBSERVATION]),
        series("action, reward, stage", &[signals::ACTION, signals::REWARD, signals::STAGE]),
        series("task state", &[signals::STATE]),
    ])
    .with_row_shares([3.0, 1.0, 1.0, 1.0])
    .into()
}

/// The scene view for a 2-D task.
pub fn scene_2d() -> ContainerLike {
    Spatial2DView::new("scene").with_origin("/scene").into()
}

/// The scene view for a 3-D task.
pub fn scene_3d() -> ContainerLike {
    Spatial3DView::new("scene").with_origin("/scene").into()
}

/// Send the layout for a recording of `kind` with `scene` as its scene view.
pub fn send(rec: &RecordingStream, kind: Kind, scene: ContainerLike) -> Result<(), rerun::RecordingStreamError> {
    let right: ContainerLike = match kind {
        Kind::Training => Grid::new([
            series("return", curves!(Return, EvalReturn)),
            series("success", curves!(Success, EvalSuccess)),
            series("replay priority: demonstration vs experience", curves!(DemoPriority, ExperiencePriority)),
            series("losses (episode means)", curves!(CriticLoss, PolicyLoss)),
            series("mean |δ|", curves!(MeanAbsTd)),
            series("mean ρ̄", curves!(MeanRhoExperience, MeanRhoDemonstration)),
            series("stability: demonstration share, |μ| and saturation", curves!(DemoShare, MeanAbsMu, MuSaturation)),
            series("stability: Q̃ − replayed return", curves!(QMinusReturn)),
            series("policy learning rate (the policy hold)", curves!(PolicyLearningRate)),
            TextDocumentView::new("run").with_origin(RUN_INFO).into(),
        ])
        .with_grid_columns(2)
        .into(),
        Kind::Episodes => Vertical::new([
            series("episode return", &[episodes::RETURN]),
            series("success, length", &[episodes::SUCCESS, episodes::LENGTH]),
            TextDocumentView::new("run").with_origin(RUN_INFO).into(),
        ])
        .into(),
    };
    let root = Horizontal::new([frames(scene), right]).with_column_shares([1.2, 1.0]);
    Blueprint::new(root)
        // Opened on the end of the recording: the last episodes, the whole curves. (The
        // per-learning-step series under /learn live on the `learning_step` timeline.)
        .with_time_panel(
            TimePanel::new()
                .with_timeline(timeline::STEP)
                .with_play_state(rerun::blueprint::components::PlayState::Following)
                .with_state(PanelState::Collapsed),
        )
        // The views are the point: the side panels (entity tree, selection) and the time
        // panel's stream list start folded away, a click from open.
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
        .send(rec, BlueprintActivation { make_active: true, make_default: true })
}
