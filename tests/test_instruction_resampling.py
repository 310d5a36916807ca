"""Redrawn training instructions: the scene sentence read back, the env's generator reproduced
on real scenes, determinism per (seed, item, epoch), and the cases that keep the stored one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scanned_clutter import make_scanned_clutter

from lgrasp_env.datasets import append_manifest, read_manifest, read_sample, write_scene
from lgrasp_env.language.instruction_templates import TEMPLATES
from lgrasp_env.language.referring_expression import mentions_image_direction
from policies.data.instruction_resampling import InstructionResampler, parse_scene_text

WORDS = {
    "macaroni and cheese box": (("macaroni and cheese box", "mac and cheese"), "box", ("blue",)),
    "cheese box": (("cheese box",), "box", ("yellow",)),
    "macaroni": (("macaroni",), "pasta", ("yellow",)),
    "ketchup bottle": (("ketchup bottle", "ketchup"), "bottle", ("red",)),
}


def test_a_scene_sentence_reads_back_into_its_names():
    names = sorted(WORDS, key=len, reverse=True)
    assert parse_scene_text("A table with a ketchup bottle.", names) == ["ketchup bottle"]
    text = "A table with macaroni and cheese box, ketchup bottle and cheese box."
    assert parse_scene_text(text, names) == [
        "macaroni and cheese box",
        "ketchup bottle",
        "cheese box",
    ]
    # "macaroni and cheese box and ketchup bottle" also reads as three objects with a
    # misplaced separator, which scene_text never writes: one reading remains.
    text = "A table with macaroni and cheese box and ketchup bottle."
    assert parse_scene_text(text, names) == ["macaroni and cheese box", "ketchup bottle"]


def test_an_ambiguous_or_foreign_sentence_gives_none():
    names = ["x, y", "x", "y", "z", "b c"]
    assert parse_scene_text("A table with x, y and z.", names) is None  # "x, y" one or two?
    assert parse_scene_text("A table with x, b c and x.", names) == ["x", "b c", "x"]
    assert parse_scene_text("A table with a mug.", names) is None
    assert parse_scene_text("An empty table.", names) is None


def _write(root: Path, scene_id: str, listed: list[str], described: dict[int, str]) -> None:
    rgb = np.zeros((32, 32, 3), np.uint8)
    rect = np.array([[16.0, 16.0, 0.0, 8.0, 4.0]])
    text = f"A table with {'a ' if len(listed) == 1 else ''}" + (
        listed[0] if len(listed) == 1 else ", ".join(listed[:-1]) + " and " + listed[-1]
    )
    names = [described[i] for i in sorted(described)]
    samples = {k: (f"pick up the {n}", rect) for k, n in enumerate(names)}
    write_scene(root, scene_id, rgb, text + ".", names, samples)
    append_manifest(root, {"id": scene_id, "object_set": "toy"})


@pytest.fixture()
def toy_data(tmp_path) -> Path:
    _write(tmp_path, "s0", ["macaroni and cheese box", "ketchup bottle", "cheese box"],
           {0: "macaroni and cheese box", 1: "ketchup bottle"})  # fmt: skip
    _write(tmp_path, "s1", ["ketchup bottle", "ketchup bottle"], {0: "ketchup bottle"})
    return tmp_path


def test_options_name_the_target_alone(toy_data):
    resampler = InstructionResampler(toy_data, 1.0, words=lambda _: WORDS)
    mac = {e.text for e in resampler.options("s0_0")}
    # "box" is not unique (the cheese box is one too); the colour tells them apart.
    assert mac == {
        "macaroni and cheese box", "mac and cheese", "blue box", "blue macaroni and cheese box"
    }  # fmt: skip
    ketchup = {e.text for e in resampler.options("s0_1")}
    assert ketchup == {"ketchup bottle", "ketchup", "bottle", "red bottle", "red ketchup bottle"}
    assert resampler.options("s1_0") == ()  # two ketchup bottles: no expression but a relation


def test_draws_are_the_generators_and_the_stored_one_stays_where_none_exists(toy_data):
    resampler = InstructionResampler(toy_data, 1.0, words=lambda _: WORDS)
    allowed = set(resampler.all_instructions("s0_1"))
    drawn = {resampler.instruction("s0_1", "stored", np.random.default_rng(i)) for i in range(200)}
    assert drawn <= allowed and len(drawn) > 20
    assert resampler.instruction("s1_0", "stored", np.random.default_rng(0)) == "stored"
    never = InstructionResampler(toy_data, 0.0, words=lambda _: WORDS)
    assert never.instruction("s0_1", "stored", np.random.default_rng(0)) == "stored"
    half = InstructionResampler(toy_data, 0.5, words=lambda _: WORDS)
    kept = [half.instruction("s0_1", "stored", np.random.default_rng(i)) for i in range(400)]
    assert 0.4 < kept.count("stored") / 400 < 0.6


def test_kinds_of_expression(toy_data):
    resampler = InstructionResampler(toy_data, 0.0, words=lambda _: WORDS)
    kinds = {
        "pick up the ketchup": "name",
        "grab the bottle": "category",
        "hand me the red bottle": "colour + category",
        "grasp the red ketchup bottle": "colour + name",
        "pick up the bottle on the left": "relation",
        "pick up the mug": "unknown",
    }
    assert {text: resampler.kind("s0_1", text) for text in kinds} == kinds
    # Redraws favour no kind: each of the four comes up about as often.
    redraw = InstructionResampler(toy_data, 1.0, words=lambda _: WORDS)
    drawn = [
        redraw.kind("s0_1", redraw.instruction("s0_1", "x", np.random.default_rng(i)))
        for i in range(800)
    ]
    for kind in ("name", "category", "colour + category", "colour + name"):
        assert 0.18 < drawn.count(kind) / 800 < 0.32, kind


def test_a_set_this_install_does_not_register_keeps_the_stored_instructions(toy_data):
    resampler = InstructionResampler(toy_data, 1.0)  # the manifest names set "toy"
    assert resampler.options("s0_1") == ()
    assert resampler.instruction("s0_1", "stored", np.random.default_rng(0)) == "stored"
    assert resampler.kind("s0_1", "pick up the ketchup") == "unknown"


def test_the_train_cli_refuses_a_probability_outside_0_1(toy_data, tmp_path):
    from lgrasp_env.cli_errors import ConfigError
    from lgrasp_env.datasets import write_split
    from policies.train import TrainConfig
    from policies.train_checks import check_train_config

    write_split(toy_data, "train", ["s0_0", "s0_1", "s1_0"])
    cfg = TrainConfig(data=toy_data, out=tmp_path / "run", resample_instructions=1.5)
    with pytest.raises(ConfigError, match=r"--resample-instructions.*\[0, 1\].*1\.5"):
        check_train_config(cfg)


@pytest.mark.parametrize("probability", [-0.1, 1.5])
def test_a_bad_probability_names_its_range(toy_data, probability):
    with pytest.raises(ValueError, match=r"probability must be in \[0, 1\]"):
        InstructionResampler(toy_data, probability)


@pytest.fixture(scope="module")
def clutter(tmp_path_factory) -> Path:
    """Real cluttered scenes of scanned objects, made by make_dataset."""
    return make_scanned_clutter(tmp_path_factory.mktemp("clutter"), 30, 96, seed=5)


def test_on_real_scenes_the_envs_own_instruction_is_one_of_the_options(clutter):
    """The scene read back from its sentence is the env's scene as far as non-spatial
    expressions go: every stored non-spatial instruction is a template of an option."""
    resampler = InstructionResampler(clutter, 1.0)
    stems = [s for r in read_manifest(clutter) for s in r["samples"]]
    checked = 0
    for stem in stems:
        stored = read_sample(clutter, stem).instruction
        if mentions_image_direction(stored):
            continue
        texts = {t.format(ref=e.text) for e in resampler.options(stem) for t in TEMPLATES}
        assert stored in texts, stem
        checked += 1
    assert checked >= 20


def test_the_dataset_redraws_per_epoch_and_repeats_per_seed(clutter):
    from policies.data import GraspAnythingDataset

    def instructions(epoch: int, probability: float, seed: int = 0) -> list[str]:
        data = GraspAnythingDataset(clutter, "test_seen", 64, True, seed=seed,
                                    resample_instructions=probability)  # fmt: skip
        data.set_epoch(epoch)
        return [data[i]["instruction"] for i in range(len(data))]

    stored = [
        read_sample(clutter, s).instruction
        for s in GraspAnythingDataset(clutter, "test_seen").stems
    ]
    assert instructions(0, 0.0) == stored
    first = instructions(0, 1.0)
    assert first == instructions(0, 1.0)
    assert first != instructions(1, 1.0) and first != instructions(0, 1.0, seed=1)
    assert sum(a != b for a, b in zip(first, stored, strict=True)) >= len(stored) // 2
    data = GraspAnythingDataset(clutter, "test_seen", 64, True, resample_instructions=1.0)
    for i in range(len(data)):
        assert data[i]["instruction"] in data.instruction_texts(i)
