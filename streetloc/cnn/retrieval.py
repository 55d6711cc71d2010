"""A place descriptor trained for retrieval: metric learning on the map drive, positives and
negatives by metres.

The street classifier of Table I (``streetloc.cnn.network``) learns what tells streets apart;
two places of one street, or look-alike blocks of two streets, are the same class to it. The
descriptor here is trained for what the K-NN asks of it: views of one place close, views of
other places far, whatever street they are on. As the place-recognition field trains
(BEVPlace++, MinkLoc3Dv2): a triplet margin loss (``pytorch-metric-learning``) over triplets
mined by metres, not by labels —

* an anchor's **positives** are the views within ``positive_m`` of it facing the same way
  (the map drive's neighbouring frames, its turned-round views with each other);
* its **negatives** are the views beyond ``negative_m`` of it, either facing;
* views in between, or at the anchor's place facing the other way, are neither (a query
  facing the other way matches the turned view, which the database holds as well).

Each mini-batch holds ``batch_size // 3`` anchor views, one positive of each (a random
map frame within ``positive_m``), and one **hard negative** of each: the view, beyond
``negative_m``, nearest to the anchor in the descriptor of the previous epoch (every map view
embedded again at each epoch's start; the first epoch's negatives are random). In the batch,
every anchor is paired with its hardest positive and hardest negative among all the batch's
views (batch-hard, :func:`metre_triplets`).

The optimiser is Adam (or SGD) at ``learning_rate``, decayed to 0 along the training's steps by
a half cosine (``schedule: cosine``; ``constant`` keeps it): the last steps, at a small rate,
settle the descriptor where a constant rate keeps it moving (measured in docs/localization.md).

Views are augmented as a query drive differs from the map's: shifted sideways by up to
``shift_px`` pixels (the query's lateral offset; 0.18 m pixels at the default extent).

The network is Table I's trunk (``LocalizationCNN``) with its fully connected layer as a
``dim``-d embedding, L2-normalised: the same convolutions, so the sparse-input inference of
``streetloc.cnn.network`` serves it. Deterministic as the classifier is (seeded, fixed threads,
CPU-independent kernels, ``streetloc.exact.exacttorch``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from torch import nn
from tqdm import tqdm

from streetloc.cnn.network import (
    LocalizationCNN,
    extract_features,
    images_to_tensor,
    inference_network,
    keep_freed_memory,
    mean_image,
    set_deterministic,
)
from streetloc.cnn.training_images import ImageStore, MemoryImages
from streetloc.exact import exactmath
from streetloc.exact.exacttorch import torch


@dataclass(frozen=True)
class RetrievalConfig:
    dim: int = 256
    epochs: int = 3
    batch_size: int = 96  # anchors + positives + hard negatives, a third each
    learning_rate: float = 0.001
    momentum: float = 0.9
    margin: float = 0.3
    positive_m: float = 5.0
    negative_m: float = 7.0
    shift_px: int = 6
    hard_negatives: bool = True
    optimizer: str = "adam"  # adam | sgd (with momentum)
    schedule: str = "cosine"  # constant | cosine: the learning rate decayed to 0 along the steps
    mining: str = "hardest"  # hardest: batch-hard triplets; all: every triplet by metres of the batch
    seed: int = 0
    threads: int = 2


def _metre_masks(xy: np.ndarray, turned: np.ndarray, positive_m: float, negative_m: float,
                 database: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(positive, negative) (n, n) masks of a batch's views by metres."""
    metres = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    positive = (metres <= positive_m) & (turned[:, None] == turned[None, :])
    np.fill_diagonal(positive, False)
    negative = metres > negative_m
    if database is not None:
        positive &= database[None, :]
        negative &= database[None, :]
    return positive, negative


def metre_triplets(xy: np.ndarray, turned: np.ndarray, emb_dist: torch.Tensor, positive_m: float,
                   negative_m: float, database: np.ndarray | None = None
                   ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Batch-hard triplets by metres: for each view ``i`` of the batch that has a positive and
    a negative, ``(i, hardest positive, hardest negative)``. A positive is another view
    within ``positive_m`` of ``i`` facing the same way (``turned`` equal), a negative a view
    beyond ``negative_m``; hardest by ``emb_dist`` (the batch's (n, n) descriptor
    distances): the farthest positive, the nearest negative. Ties go to the lower index.
    ``database`` (per view): only those views may be positives and negatives."""
    positive, negative = _metre_masks(xy, turned, positive_m, negative_m, database)
    anchors = np.flatnonzero(positive.any(1) & negative.any(1))
    if len(anchors) == 0:
        empty = torch.zeros(0, dtype=torch.int64)
        return empty, empty, empty
    d = emb_dist.detach()[torch.from_numpy(anchors)]
    pos_mask = torch.from_numpy(positive[anchors])
    neg_mask = torch.from_numpy(negative[anchors])
    hardest_pos = torch.where(pos_mask, d, torch.full_like(d, -np.inf)).argmax(1)
    hardest_neg = torch.where(neg_mask, d, torch.full_like(d, np.inf)).argmin(1)
    return torch.from_numpy(anchors), hardest_pos, hardest_neg


def all_metre_triplets(xy: np.ndarray, turned: np.ndarray, positive_m: float, negative_m: float,
                       database: np.ndarray | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Every triplet by metres of a batch: each view ``i``, each of its positives (another view
    within ``positive_m`` facing the same way) and each of its negatives (beyond
    ``negative_m``), in index order; ``database`` as for :func:`metre_triplets`."""
    positive, negative = _metre_masks(xy, turned, positive_m, negative_m, database)
    a, p = np.nonzero(positive)
    counts = negative[a].sum(1)
    n = np.nonzero(negative[a])[1]
    return (torch.from_numpy(np.repeat(a, counts)), torch.from_numpy(np.repeat(p, counts)),
            torch.from_numpy(n.astype(np.int64)))


def positive_partners(xy: np.ndarray, positive_m: float) -> list[np.ndarray]:
    """Per map frame, the other frames within ``positive_m`` of it."""
    from scipy.spatial import cKDTree

    tree = cKDTree(xy)
    near = tree.query_ball_point(xy, positive_m)
    return [np.array(sorted(j for j in n if j != i), dtype=np.int64) for i, n in enumerate(near)]


def shift_sideways(images: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """(n, 224, 224, 3) views shifted by ``shifts[i]`` columns (positive: to the right),
    the uncovered columns empty (0): the scan seen from beside the map drive's line, to the
    nearest pixel."""
    out = np.zeros_like(images)
    for i, s in enumerate(shifts.astype(int)):
        if s > 0:
            out[i, :, s:] = images[i, :, :-s]
        elif s < 0:
            out[i, :, :s] = images[i, :, -s:]
        else:
            out[i] = images[i]
    return out


@dataclass(frozen=True)
class ViewKind:
    """One kind of view that every frame of the drive has."""

    store: int  # which of the drive's image stores holds it (one image per frame)
    turned: bool = False  # facing the other way from the drive's heading
    rot180: bool = False  # the store's image turned by 180° (the 360° scan from the other heading)
    database: bool = True  # a view the database holds: it may be another view's positive or negative


@dataclass(frozen=True)
class DriveViews:
    """A drive's views for training: image stores of one image per frame, and the kinds of view
    made from them. Anchors are drawn from every kind; positives and negatives are database
    views only, so that a query modality the database does not hold (the camera's depth against
    the LiDAR map) is pulled towards the database's views, never the other way."""

    stores: tuple[ImageStore, ...]
    kinds: tuple[ViewKind, ...]

    @staticmethod
    def lidar_scans(images: np.ndarray | ImageStore) -> DriveViews:
        """360° scans' images and the same turned by 180°: the ``lidar`` database's views."""
        store = MemoryImages(images) if isinstance(images, np.ndarray) else images
        return DriveViews((store,), (ViewKind(0), ViewKind(0, turned=True, rot180=True)))

    def images(self, frames: np.ndarray, kinds: np.ndarray) -> np.ndarray:
        """The views (``frames[i]``, ``kinds[i]``), read in frame order from each store."""
        out = np.empty((len(frames), 224, 224, 3), np.uint8)
        for store in np.unique([self.kinds[k].store for k in kinds]):
            rows = np.flatnonzero([self.kinds[k].store == store for k in kinds])
            order = rows[np.argsort(frames[rows], kind="stable")]
            out[order] = self.stores[store].take(frames[order])
        flip = np.array([self.kinds[k].rot180 for k in kinds], dtype=bool)
        out[flip] = out[flip][:, ::-1, ::-1]
        return out


def embed_descriptors(model: LocalizationCNN, images: np.ndarray, batch_size: int = 64,
                      network=None, sparse_input: bool = True) -> np.ndarray:
    """The L2-normalised ``dim``-d descriptors of (n, 224, 224, 3) uint8 views."""
    feats = extract_features(model, images, "fc", batch_size, network, sparse_input=sparse_input)
    norms = np.sqrt(np.einsum("ij,ij->i", feats.astype(np.float64), feats.astype(np.float64)))
    return (feats / np.maximum(norms, 1e-12)[:, None]).astype(np.float32)


def _all_view_descriptors(model: LocalizationCNN, views: DriveViews, n: int) -> np.ndarray:
    """Descriptors of every view, kind after kind: (len(kinds) · n, dim)."""
    model.eval()
    net = inference_network(model, sparse_input=True)
    out = []
    for k in range(len(views.kinds)):
        for start in range(0, n, 256):
            frames = np.arange(start, min(start + 256, n))
            out.append(embed_descriptors(model, views.images(frames, np.full(len(frames), k)), network=net))
    model.train()
    return np.concatenate(out)


def _hard_negatives(desc: np.ndarray, xy: np.ndarray, frames: np.ndarray, kinds: np.ndarray,
                    views: DriveViews, negative_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per anchor view (``frames``, ``kinds``), the database view (frame, kind) beyond
    ``negative_m`` nearest to it in ``desc`` (every view's descriptor, kind after kind)."""
    n = len(xy)
    anchors = desc[frames + n * kinds]
    sims = anchors.astype(np.float64) @ desc.astype(np.float64).T  # unit vectors: nearest = most similar
    far = np.hypot(xy[frames, None, 0] - xy[None, :, 0], xy[frames, None, 1] - xy[None, :, 1]) > negative_m
    allowed = np.concatenate([far if kind.database else np.zeros_like(far) for kind in views.kinds], axis=1)
    sims[~allowed] = -np.inf
    best = sims.argmax(1)
    return best % n, best // n


def _positive_views(rng: np.random.Generator, anchor: np.ndarray, kinds: np.ndarray, views: DriveViews,
                    near: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per anchor view, a random database view facing the same way within ``positive_m``
    (``near``: per frame, the frames within it, itself included) other than itself."""
    frames, out_kinds = np.empty(len(anchor), np.int64), np.empty(len(anchor), np.int64)
    for i, (a, k) in enumerate(zip(anchor, kinds)):
        turned = views.kinds[k].turned
        options = [(f, j) for j, kind in enumerate(views.kinds) if kind.database and kind.turned == turned
                   for f in near[a] if (f, j) != (a, k)]
        options = options or [(a, k)]  # alone in its place: the view itself, shifted otherwise
        frames[i], out_kinds[i] = options[rng.integers(len(options))]
    return frames, out_kinds


def train_place_descriptor(views: DriveViews | np.ndarray, xy: np.ndarray, cfg: RetrievalConfig,
                           progress: str | None = None) -> tuple[LocalizationCNN, list[dict]]:
    """Train on a drive's views (a :class:`DriveViews`, or an (n, 224, 224, 3) uint8 array of
    360° scans' images: :meth:`DriveViews.lidar_scans`) and the frames' (n, 2) positions;
    returns the model (``fc`` the embedding) and the per-iteration curve. Each epoch every
    frame is an anchor once, in a random one of its kinds of view. ``progress``: a progress
    bar's label (on a terminal), none without it."""
    from pytorch_metric_learning import losses

    set_deterministic(cfg.seed, cfg.threads)
    keep_freed_memory()
    if not isinstance(views, DriveViews):
        views = DriveViews.lidar_scans(views)
    n = len(views.stores[0])
    xy = np.asarray(xy, np.float64)
    near = [np.concatenate([[i], p]) for i, p in enumerate(positive_partners(xy, cfg.positive_m))]
    # A frame with no other frame near it has a positive only in another kind of view.
    cross = any(not k.database for k in views.kinds)
    usable = np.flatnonzero([len(p) > 1 or cross for p in near])
    first_database = next(k for k in views.kinds if k.database)
    model = LocalizationCNN(cfg.dim, mean_image(views.stores[first_database.store]))
    opt = (torch.optim.Adam(model.parameters(), lr=cfg.learning_rate) if cfg.optimizer == "adam"
           else torch.optim.SGD(model.parameters(), lr=cfg.learning_rate, momentum=cfg.momentum))
    loss_fn = losses.TripletMarginLoss(margin=cfg.margin)
    rng = np.random.default_rng(cfg.seed)
    per_batch = cfg.batch_size // 3
    database = np.array([k.database for k in views.kinds], dtype=bool)
    facing = np.array([k.turned for k in views.kinds], dtype=bool)
    curve, iteration = [], 0
    total_steps = cfg.epochs * -(-len(usable) // per_batch)
    steps = tqdm(total=total_steps, desc=progress, unit="step", leave=False,
                 disable=None if progress else True)
    model.train()
    for epoch in range(cfg.epochs):
        desc = _all_view_descriptors(model, views, n) if cfg.hard_negatives and epoch > 0 else None
        order = rng.permutation(usable)
        for start in range(0, len(order), per_batch):
            anchor = order[start:start + per_batch]
            m = len(anchor)
            kind_a = rng.integers(0, len(views.kinds), m)
            partner, kind_p = _positive_views(rng, anchor, kind_a, views, near)
            if desc is not None:
                negative, kind_n = _hard_negatives(desc, xy, anchor, kind_a, views, cfg.negative_m)
            else:
                negative = rng.integers(0, n, m)
                kind_n = rng.choice(np.flatnonzero(database), m)
            frames = np.concatenate([anchor, partner, negative])
            kinds = np.concatenate([kind_a, kind_p, kind_n])
            shifts = rng.integers(-cfg.shift_px, cfg.shift_px + 1, len(frames))
            batch = shift_sideways(views.images(frames, kinds), shifts)
            if cfg.schedule == "cosine":  # the cosine by streetloc.exact (the same on every CPU)
                decay = 0.5 * (1.0 + float(exactmath.cos(np.array(math.pi * iteration / total_steps))))
                for group in opt.param_groups:
                    group["lr"] = cfg.learning_rate * decay
            opt.zero_grad()
            emb = nn.functional.normalize(model(images_to_tensor(batch)), dim=1)
            # Batch distances for mining; the loss measures its own from the same embeddings.
            dist = torch.cdist(emb.detach().double(), emb.detach().double())
            if cfg.mining == "all":
                a, p, ng = all_metre_triplets(xy[frames], facing[kinds], cfg.positive_m, cfg.negative_m,
                                              database[kinds])
            else:
                a, p, ng = metre_triplets(xy[frames], facing[kinds], dist, cfg.positive_m, cfg.negative_m,
                                          database[kinds])
            loss = loss_fn(emb, indices_tuple=(a, p, ng))
            loss.backward()
            opt.step()
            iteration += 1
            steps.update()
            curve.append({"iteration": iteration, "epoch": epoch + 1, "loss": round(loss.item(), 6),
                          "triplets": len(a)})
    steps.close()
    model.eval()
    return model, curve


def save_descriptor(path, model: LocalizationCNN, cfg: RetrievalConfig, meta: dict) -> None:
    torch.save({"state_dict": model.state_dict(), "config": asdict(cfg), "meta": meta}, path)


def load_descriptor(path) -> tuple[LocalizationCNN, RetrievalConfig, dict]:
    blob = torch.load(path, map_location="cpu", weights_only=False)
    cfg = RetrievalConfig(**blob["config"])
    model = LocalizationCNN(cfg.dim)
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model, cfg, blob["meta"]
