"""Vision benchmarks: the frozen beta-VAE encoder (one torch thread, 64x64 images).

    encoder_latency_b1_ms        median ms to encode one uint8 (64, 64, 3) image (target <= 1)
    encoder_images_per_s_b256    images/s encoding batches of 256
    transform_latency_b1_ms      median ms of the TorchRL transform on a batch-[] tensordict
                                 (tensordict bookkeeping included)
    vae_train_images_per_s_{1thread,2threads}   training throughput at batch 128 (train_vae
                                 uses 2 threads by default; on a busy machine 1 is faster)
    set_cnn_latency_b1_ms        median ms of the set perception (rmpl.perception.set_cnn, 3
                                 slots) on one image: obs.deploy.source=set_cnn runs it once per
                                 episode (target <= 2, as a reading at every step would need)
    set_cnn_train_images_per_s   its training throughput at batch 128, one thread (how long
                                 obs.deploy.cnn.epochs take: epochs * 0.8 * scenes / this)

Weights are random with non-trivial BatchNorm statistics: the cost does not depend on them.
"""

from __future__ import annotations

import time

import torch
from tensordict import TensorDict

from rmpl.bench import Metric


def _median_ms(fn, n: int, warmup: int = 20) -> float:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    ts.sort()
    return 1e3 * ts[len(ts) // 2]


def _vae(image_size: int, latent_dim: int):
    from rmpl.vision.vae import BetaVAE

    torch.manual_seed(0)
    vae = BetaVAE(image_size, latent_dim).train()
    with torch.no_grad():
        vae.encode(torch.randint(0, 256, (64, image_size, image_size, 3), dtype=torch.uint8))
    return vae.eval()


def run(quick: bool = False, image_size: int = 64, latent_dim: int = 16) -> dict[str, Metric]:
    from rmpl.vision.transform import VAEEncoderTransform
    from rmpl.vision.vae import vae_loss

    torch.set_num_threads(1)
    vae = _vae(image_size, latent_dim)
    tr = VAEEncoderTransform(vae)
    enc = tr.encoder
    s = image_size
    x1 = torch.randint(0, 256, (s, s, 3), dtype=torch.uint8)
    lat = _median_ms(lambda: enc(x1), 200 if quick else 2000)
    xb = torch.randint(0, 256, (256, s, s, 3), dtype=torch.uint8)
    t_b = _median_ms(lambda: enc(xb), 3 if quick else 20, warmup=2)
    td = TensorDict({"pixels": x1}, [])
    t_tr = _median_ms(lambda: tr._call(td.clone(False)), 200 if quick else 2000)

    model = _vae(image_size, latent_dim).train()
    opt = torch.optim.Adam(model.parameters(), 1e-3)
    xt = torch.randint(0, 256, (128, s, s, 3), dtype=torch.uint8)

    def step():
        loss, _ = vae_loss(model, xt, 1.0)
        opt.zero_grad()
        loss.backward()
        opt.step()

    train = {}
    for threads in (1, 2):
        torch.set_num_threads(threads)
        train[threads] = _median_ms(step, 3 if quick else 10, warmup=2)
    torch.set_num_threads(1)
    from rmpl.perception.set_cnn import SetPerception, _Positions, perception_loss
    from rmpl.vision.vae import to_float_image

    torch.manual_seed(0)
    net = SetPerception(s, 3, torch.zeros(4, 3), torch.ones(4, 3)).eval()
    t_cnn = _median_ms(lambda: net(x1), 200 if quick else 2000)
    pos = _Positions(net).train()
    opt = torch.optim.Adam(pos.parameters(), 1e-3)
    goal, ob, mask = torch.rand(128, 3), torch.rand(128, 3, 3), torch.ones(128, 3, dtype=torch.bool)

    def cnn_step():
        loss = perception_loss(pos(to_float_image(xt)), goal, ob, mask)
        opt.zero_grad()
        loss.backward()
        opt.step()

    t_cnn_train = _median_ms(cnn_step, 3 if quick else 10, warmup=2)
    return {
        "encoder_latency_b1_ms": Metric(lat, 1.0, "ms", "max"),
        "encoder_images_per_s_b256": Metric(256 / (t_b / 1e3), None, "img/s"),
        "transform_latency_b1_ms": Metric(t_tr, None, "ms", "max"),
        "vae_train_images_per_s_1thread": Metric(128 / (train[1] / 1e3), None, "img/s"),
        "vae_train_images_per_s_2threads": Metric(128 / (train[2] / 1e3), None, "img/s"),
        "set_cnn_latency_b1_ms": Metric(t_cnn, 2.0, "ms", "max"),
        "set_cnn_train_images_per_s": Metric(128 / (t_cnn_train / 1e3), None, "img/s"),
    }
