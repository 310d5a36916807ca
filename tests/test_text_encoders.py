"""Text encoders: bundled MiniLM offline (384-d, deterministic, cached), CLIP from a folder."""

from __future__ import annotations

import json

import pytest
import torch

from lgrasp_env.exceptions import AssetError, UnknownNameError
from policies.text_encoders import ClipTextEncoder, build_text_encoder


@pytest.fixture(scope="module")
def minilm():
    return build_text_encoder("minilm")


def test_minilm_is_384d_normalised_and_deterministic(minilm):
    texts = ["pick up the red mug", "grasp the banana", "pick up the red mug"]
    out = minilm.encode(texts)
    assert minilm.dim == 384 and out.shape == (3, 384) and out.dtype == torch.float32
    torch.testing.assert_close(out.norm(dim=1), torch.ones(3))
    torch.testing.assert_close(out[0], out[2])
    minilm.clear_cache()
    torch.testing.assert_close(minilm.encode(texts[:1])[0], out[0], atol=1e-6, rtol=1e-5)
    assert not any(p.requires_grad for p in minilm.model.parameters())


def test_minilm_embeddings_carry_meaning(minilm):
    mug, cup, weather = minilm.encode(
        ["pick up the red mug", "grasp the red cup", "the weather is sunny today"]
    )
    assert float(mug @ cup) > float(mug @ weather) + 0.2


def test_cache_encodes_each_instruction_once(minilm, monkeypatch):
    minilm.clear_cache()
    minilm.encode(["grab the spoon", "grab the spoon", "grab the fork"])
    assert minilm.cache_size == 2

    def refuse(texts):
        raise AssertionError(f"re-encoded {texts}")

    monkeypatch.setattr(minilm, "_encode_uncached", refuse)
    assert minilm.encode(["grab the fork", "grab the spoon"]).shape == (2, 384)
    with pytest.raises(TypeError, match="list of strings"):
        minilm.encode("grab the fork")  # type: ignore[arg-type]


def _tiny_clip_folder(path):
    """A randomly initialised 2-layer CLIP text tower with a byte-level BPE tokenizer."""
    from tokenizers.pre_tokenizers import ByteLevel
    from transformers import CLIPTextConfig, CLIPTextModelWithProjection, CLIPTokenizer

    chars = sorted(ByteLevel.alphabet())
    vocab = {c: i for i, c in enumerate(chars + [c + "</w>" for c in chars])}
    vocab |= {"<|startoftext|>": len(vocab), "<|endoftext|>": len(vocab) + 1}
    path.mkdir()
    (path / "vocab.json").write_text(json.dumps(vocab))
    (path / "merges.txt").write_text("#version: 0.2\n")
    CLIPTokenizer(str(path / "vocab.json"), str(path / "merges.txt")).save_pretrained(path)
    config = CLIPTextConfig(
        vocab_size=len(vocab),
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=2,
        num_attention_heads=4,
        max_position_embeddings=77,
        projection_dim=24,
        bos_token_id=vocab["<|startoftext|>"],
        eos_token_id=vocab["<|endoftext|>"],
        pad_token_id=vocab["<|endoftext|>"],
    )
    torch.manual_seed(0)
    CLIPTextModelWithProjection(config).save_pretrained(path)
    return path


def test_clip_from_local_folder(tmp_path):
    folder = _tiny_clip_folder(tmp_path / "clip")
    encoder = build_text_encoder("clip", folder)
    assert isinstance(encoder, ClipTextEncoder) and encoder.dim == 24
    out = encoder.encode(["pick up the mug", "pick up the bowl", "pick up the mug"])
    assert out.shape == (3, 24)
    torch.testing.assert_close(out[0], out[2])
    assert (out[0] - out[1]).abs().max() > 1e-4
    assert encoder.cache_size == 2


def test_clip_errors_name_the_missing_file(tmp_path):
    with pytest.raises(AssetError, match="needs a local weights folder"):
        build_text_encoder("clip")
    with pytest.raises(AssetError, match="not found: .*nowhere"):
        build_text_encoder("clip", tmp_path / "nowhere")
    folder = _tiny_clip_folder(tmp_path / "clip")
    (folder / "model.safetensors").unlink()
    with pytest.raises(AssetError, match="lacks model.safetensors"):
        build_text_encoder("clip", folder)
    (folder / "config.json").unlink()
    with pytest.raises(AssetError, match="lacks config.json"):
        build_text_encoder("clip", folder)


def test_minilm_missing_files_and_unknown_name(tmp_path):
    with pytest.raises(AssetError, match="lacks modules.json"):
        build_text_encoder("minilm", tmp_path)
    with pytest.raises(UnknownNameError, match="Valid choices: clip, minilm"):
        build_text_encoder("bert")
