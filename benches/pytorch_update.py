#!/usr/bin/env python3
"""The learner's update written in PyTorch, as a researcher would write it from the thesis's
code (TD3_s_network.py): the baseline `learner bench` is compared against
(`benches/learner_vs_pytorch.sh` runs both).

Same networks as `agent/src/nets.rs` for the non-visual κ mode (state 5 → 400 → LN → ReLU →
300 → LN, the κ branch 1 → 32 → n subtracted before the tanh; critics read (state, a/bound)),
the same default hyperparameters (`common/src/config/agent.rs`), the same synthetic batches'
shapes and ranges (`learner/src/bench.rs`), batch 64, one thread by default.

Two flavours:
  plain  — what the thesis's code and most tutorials do: two critic modules, torch.optim.Adam
           with its defaults (on CPU the per-parameter loop), a Python loop of
           `t.data.copy_(tau*s + (1-tau)*t)` for the soft update, the actor loss back-propagated
           through the critic's weights too.
  tuned  — the same mathematics with PyTorch's own speed-ups: Adam(fused=True), one
           torch._foreach_lerp_ for the soft update, critic weights frozen during the actor's
           backward.

Prints one JSON line: updates_per_second, algo, flavour, threads, device, torch.
"""
import argparse
import json
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

STATE, KAPPA_HIDDEN, HIDDEN = 5, 32, (400, 300)
OBS = STATE + 1  # + κ
GAMMA, REWARD_SCALE, ACTION_L2, BOUND = 0.99, 0.01, 0.1, 0.1
TD3 = dict(actor_lr=2.5e-5, critic_lr=2.5e-4, tau=0.01, policy_delay=2, noise=0.02, clip=0.05)
DDPG = dict(actor_lr=2.5e-5, critic_lr=2.5e-4, tau=0.01)
DDQN = dict(lr=2.5e-4, target_update_every=2, actions=9)
RING = 16


class Dense(nn.Module):
    def __init__(self, inp):
        super().__init__()
        self.fc1, self.ln1 = nn.Linear(inp, HIDDEN[0]), nn.LayerNorm(HIDDEN[0])
        self.fc2, self.ln2 = nn.Linear(HIDDEN[0], HIDDEN[1]), nn.LayerNorm(HIDDEN[1])

    def forward(self, x):
        return self.ln2(self.fc2(F.relu(self.ln1(self.fc1(x)))))


class Kappa(nn.Module):
    def __init__(self, out):
        super().__init__()
        self.fc1, self.fc2 = nn.Linear(1, KAPPA_HIDDEN), nn.Linear(KAPPA_HIDDEN, out)

    def forward(self, obs):
        return self.fc2(F.relu(self.fc1(obs[:, STATE:STATE + 1])))


class Actor(nn.Module):
    def __init__(self, n=2):
        super().__init__()
        self.state, self.head, self.kappa = Dense(STATE), nn.Linear(HIDDEN[1], n), Kappa(n)

    def forward(self, obs):
        pre = self.head(F.relu(self.state(obs[:, :STATE]))) - self.kappa(obs)
        return torch.tanh(pre) * BOUND


class Critic(nn.Module):
    def __init__(self, n=2):
        super().__init__()
        self.state, self.head = Dense(STATE + n), nn.Linear(HIDDEN[1], 1)

    def forward(self, obs, a):
        x = torch.cat([obs[:, :STATE], a / BOUND], 1)
        return self.head(F.relu(self.state(x))).squeeze(1)


class QNet(nn.Module):
    def __init__(self, n):
        super().__init__()
        self.state, self.head, self.kappa = Dense(STATE), nn.Linear(HIDDEN[1], n), Kappa(n)

    def forward(self, obs):
        return self.head(F.relu(self.state(obs[:, :STATE]))) - self.kappa(obs)


def copy_of(net):
    t = type(net)(*([net.head.out_features] if isinstance(net, QNet) else []))
    t.load_state_dict(net.state_dict())
    return t


def soft_update(target, source, tau, tuned):
    with torch.no_grad():
        if tuned:
            torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
        else:
            for t, s in zip(target.parameters(), source.parameters()):
                t.data.copy_(tau * s.data + (1.0 - tau) * t.data)


def adam(params, lr, tuned):
    return torch.optim.Adam(params, lr=lr, fused=True) if tuned else torch.optim.Adam(params, lr=lr)


def actor_loss(q, a):
    return -q.mean() + ((a / BOUND) ** 2).mean() * ACTION_L2


def frozen(critic, tuned):
    """A context in which the critic's weights take no gradient (tuned flavour only)."""
    class Ctx:
        def __enter__(self):
            if tuned:
                for p in critic.parameters():
                    p.requires_grad_(False)

        def __exit__(self, *a):
            if tuned:
                for p in critic.parameters():
                    p.requires_grad_(True)
    return Ctx()


class Td3:
    def __init__(self, tuned):
        self.tuned = tuned
        self.actor, self.critics = Actor(), [Critic(), Critic()]
        self.actor_t, self.critics_t = copy_of(self.actor), [copy_of(c) for c in self.critics]
        self.actor_opt = adam(self.actor.parameters(), TD3["actor_lr"], tuned)
        cparams = [p for c in self.critics for p in c.parameters()]
        self.critic_opt = adam(cparams, TD3["critic_lr"], tuned)
        self.updates = 0

    def update(self, b):
        obs, act, r, obs2, done, w = b
        with torch.no_grad():
            noise = (torch.randn_like(act) * TD3["noise"]).clamp(-TD3["clip"], TD3["clip"])
            a2 = (self.actor_t(obs2) + noise).clamp(-BOUND, BOUND)
            q_next = torch.min(self.critics_t[0](obs2, a2), self.critics_t[1](obs2, a2))
            y = r + (1.0 - done) * q_next * GAMMA
        q1, q2 = self.critics[0](obs, act), self.critics[1](obs, act)
        loss = ((q1 - y) ** 2 * w).mean() + ((q2 - y) ** 2 * w).mean()
        self.critic_opt.zero_grad()
        loss.backward()
        self.critic_opt.step()
        td = (q1 - y).detach().tolist()
        q_mean = q1.detach().mean().item()
        self.updates += 1
        if self.updates % TD3["policy_delay"] == 0:
            with frozen(self.critics[0], self.tuned):
                a = self.actor(obs)
                al = actor_loss(self.critics[0](obs, a), a)
                self.actor_opt.zero_grad()
                al.backward()
            self.actor_opt.step()
            soft_update(self.actor_t, self.actor, TD3["tau"], self.tuned)
            for t, s in zip(self.critics_t, self.critics):
                soft_update(t, s, TD3["tau"], self.tuned)
        return loss.item(), td, q_mean


class Ddpg:
    def __init__(self, tuned):
        self.tuned = tuned
        self.actor, self.critic = Actor(), Critic()
        self.actor_t, self.critic_t = copy_of(self.actor), copy_of(self.critic)
        self.actor_opt = adam(self.actor.parameters(), DDPG["actor_lr"], tuned)
        self.critic_opt = adam(self.critic.parameters(), DDPG["critic_lr"], tuned)

    def update(self, b):
        obs, act, r, obs2, done, w = b
        with torch.no_grad():
            y = r + (1.0 - done) * self.critic_t(obs2, self.actor_t(obs2)) * GAMMA
        q = self.critic(obs, act)
        loss = ((q - y) ** 2 * w).mean()
        self.critic_opt.zero_grad()
        loss.backward()
        self.critic_opt.step()
        td = (q - y).detach().tolist()
        q_mean = q.detach().mean().item()
        with frozen(self.critic, self.tuned):
            a = self.actor(obs)
            al = actor_loss(self.critic(obs, a), a)
            self.actor_opt.zero_grad()
            al.backward()
        self.actor_opt.step()
        soft_update(self.actor_t, self.actor, DDPG["tau"], self.tuned)
        soft_update(self.critic_t, self.critic, DDPG["tau"], self.tuned)
        return loss.item(), td, q_mean


class Ddqn:
    def __init__(self, tuned):
        self.tuned = tuned
        self.online = QNet(DDQN["actions"])
        self.target = copy_of(self.online)
        self.opt = adam(self.online.parameters(), DDQN["lr"], tuned)
        self.updates = 0

    def update(self, b):
        obs, act, r, obs2, done, w = b
        idx = act.squeeze(1).round().long()
        with torch.no_grad():
            best = self.online(obs2).argmax(1, keepdim=True)
            y = r + (1.0 - done) * self.target(obs2).gather(1, best).squeeze(1) * GAMMA
        q = self.online(obs).gather(1, idx.unsqueeze(1)).squeeze(1)
        loss = ((q - y) ** 2 * w).mean()
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        td = (q - y).detach().tolist()
        q_mean = q.detach().mean().item()
        self.updates += 1
        if self.updates % DDQN["target_update_every"] == 0:
            self.target.load_state_dict(self.online.state_dict())
        return loss.item(), td, q_mean


def synthetic(algo, g):
    """A batch like `learner/src/bench.rs`'s, built from host lists each time (the learner
    decodes its batch from the wire into new tensors on every update, too)."""
    n = 64
    u = lambda lo, hi, *shape: (torch.rand(*shape, generator=g) * (hi - lo) + lo).tolist()
    obs, obs2 = u(-0.3, 0.3, n, OBS), u(-0.3, 0.3, n, OBS)
    if algo == "ddqn":
        act = torch.randint(0, DDQN["actions"], (n, 1), generator=g).float().tolist()
    else:
        act = u(-BOUND, BOUND, n, 2)
    r = u(-2.0, 4.0, n)
    done = (torch.rand(n, generator=g) < 0.03).float().tolist()
    return obs, act, r, obs2, done, [1.0] * n


def tensors(b):
    obs, act, r, obs2, done, w = b
    t = torch.tensor
    return t(obs), t(act), t(r) * REWARD_SCALE, t(obs2), t(done), t(w)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--algo", default="td3", choices=["td3", "ddpg", "ddqn"])
    p.add_argument("--flavour", default="plain", choices=["plain", "tuned"])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--updates", type=int, default=3000)
    p.add_argument("--warmup", type=int, default=200)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(7)
    ring = [synthetic(a.algo, g) for _ in range(RING)]
    agent = {"td3": Td3, "ddpg": Ddpg, "ddqn": Ddqn}[a.algo](a.flavour == "tuned")
    loss = 0.0
    for i in range(a.warmup):
        loss, _, _ = agent.update(tensors(ring[i % RING]))
    start = time.perf_counter()
    for i in range(a.updates):
        loss, _, _ = agent.update(tensors(ring[i % RING]))
    wall = time.perf_counter() - start
    print(json.dumps({
        "updates_per_second": a.updates / wall, "wall_s": wall, "algo": a.algo,
        "flavour": a.flavour, "threads": a.threads, "device": "cpu", "batch": 64,
        "last_critic_loss": loss, "torch": torch.__version__,
    }))


if __name__ == "__main__":
    main()
