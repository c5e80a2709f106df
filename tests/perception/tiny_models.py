"""TINY RANDOMLY INITIALISED Grounding DINO and SAM, built from configs: STAND-INS.

They have the real architectures and processors but random weights and a 12-word
vocabulary, so they exercise the plumbing (loading a folder, pre- and post-processing, boxes
and masks of the right shapes) and nothing about detection quality.
"""

from __future__ import annotations

from pathlib import Path

from demoforge.perception.deps import require_transformers

VOCAB = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]", ".", "green", "blue", "block", "mug"]


def save_tiny_grounding_dino(folder: Path, seed: int = 0) -> Path:
    """Write a tiny random Grounding DINO (model + processor) to ``folder``; return it."""
    transformers = require_transformers("the tiny Grounding DINO")
    import torch

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "vocab.txt").write_text("\n".join(VOCAB) + "\n", encoding="utf-8")
    tokenizer = transformers.BertTokenizer(str(folder / "vocab.txt"))
    config = transformers.GroundingDinoConfig(
        backbone_config=transformers.SwinConfig(
            image_size=64,
            patch_size=4,
            embed_dim=8,
            depths=[1, 1, 1, 1],
            num_heads=[1, 1, 1, 1],
            window_size=2,
            out_features=["stage2", "stage3", "stage4"],
        ),
        text_config=transformers.BertConfig(
            vocab_size=len(VOCAB),
            hidden_size=32,
            num_hidden_layers=1,
            num_attention_heads=2,
            intermediate_size=32,
            max_position_embeddings=64,
        ),
        d_model=32,  # a multiple of 32: GroupNorm(32, d_model)
        encoder_layers=1,
        decoder_layers=1,
        encoder_ffn_dim=32,
        decoder_ffn_dim=32,
        encoder_attention_heads=2,
        decoder_attention_heads=2,
        num_queries=10,
        num_feature_levels=3,
        encoder_n_points=1,
        decoder_n_points=1,
        max_text_len=32,
        use_pretrained_backbone=False,
    )
    torch.manual_seed(seed)
    model = transformers.GroundingDinoForObjectDetection(config)
    images = transformers.GroundingDinoImageProcessor(
        size={"shortest_edge": 64, "longest_edge": 96}
    )
    model.save_pretrained(folder)
    processor = transformers.GroundingDinoProcessor(image_processor=images, tokenizer=tokenizer)
    processor.save_pretrained(folder)
    return folder


def save_tiny_sam(folder: Path, seed: int = 0) -> Path:
    """Write a tiny random SAM (model + processor, 64 px input) to ``folder``; return it."""
    transformers = require_transformers("the tiny SAM")
    import torch

    config = transformers.SamConfig(
        vision_config={
            "hidden_size": 16,
            "output_channels": 16,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "image_size": 64,
            "patch_size": 8,
            "mlp_dim": 32,
            "global_attn_indexes": [0],
            "window_size": 4,
            "num_pos_feats": 8,  # 2 x 8 = the prompt encoder's hidden size
        },
        prompt_encoder_config={
            "hidden_size": 16,
            "image_size": 64,
            "patch_size": 8,
            "mask_input_channels": 4,
        },
        mask_decoder_config={
            "hidden_size": 16,
            "mlp_dim": 32,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "iou_head_hidden_dim": 16,
        },
    )
    torch.manual_seed(seed)
    transformers.SamModel(config).save_pretrained(folder)
    images = transformers.SamImageProcessor(
        size={"longest_edge": 64}, pad_size={"height": 64, "width": 64}
    )
    transformers.SamProcessor(image_processor=images).save_pretrained(folder)
    return folder
