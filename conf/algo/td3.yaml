# TD3 with prioritized replay (paper Appendix A.2 table where it gives a value).
actor_hidden: [100, 100]   # actor MLP hidden widths, Tanh (the paper's 2 x 100)
critic_hidden: [500, 500]  # critic MLP hidden widths, ReLU (the paper's 2 x 500)
lr: 1.0e-3                 # Adam learning rate of the actor (the paper's 1e-3)
lr_critic: ${algo.lr}      # Adam learning rate of the twin critics (default: algo.lr)
batch_size: 64             # transitions per TD3 update (the paper's 64)
gamma: 0.99                # discount per env step (gamma^n over an n-step transition)
tau: 0.005                 # Polyak rate of the target networks, applied at every actor update
policy_noise: 0.2          # std of TD3's target-policy smoothing noise, in action units (the paper's 0.2)
noise_clip: 0.5            # the smoothing noise is clipped to +-noise_clip
policy_delay: 2            # critic updates per actor and target-network update (TD3's delay)
noise: gaussian            # gaussian | ou
sigma_init: 0.5            # exploration noise std on the [-1, 1] action at the start (the paper's 0.5 -> 0.3)
sigma_end: 0.3             # exploration noise std after sigma_anneal_steps (the paper's 0.3)
sigma_anneal_steps: 100000 # env steps of the RL phase (warm-up included) over which sigma falls linearly
replay_size: 300000        # replay capacity in transitions, FIFO beyond it (the paper's memory size)
prioritized: true          # prioritized experience replay (Schaul et al. 2016) | false: uniform replay
alpha: 0.6                 # PER priority exponent: P(i) ~ (|delta_i| + eps)^alpha
beta: 0.4                  # PER importance-sampling exponent; fixed unless beta_end is set
beta_end: null             # e.g. 1.0: anneal beta linearly to it (Schaul et al. 2016)
beta_anneal_steps: 100000  # env steps from the first RL step over which beta reaches beta_end
n_step: 1                  # env steps per stored transition (n-step return; 1: one-step TD)
utd: 1                     # gradient updates per update round
update_every: 1            # env steps per update round (update-to-data ratio = utd / update_every)
bc_weight: 0.0             # behaviour-cloning term towards demonstration actions
actor_l2: 0.0              # mean(a^2) penalty in the actor loss
normalize_q: false         # actor loss -Q / mean|Q|
q_weight_ramp: 0           # env steps over which the actor's -Q term ramps in from 0 (0: off)
update_path: fast          # fast: rmpl.td3_fast (hand-written, tested equal to TorchRL's) | torchrl: TorchRL's TD3Loss
matmul_precision: ieee     # ieee (fp32) | bf16: bfloat16 inputs to the update's matrix products
                           # (fp32 accumulation; opt-in, rmpl/loss.py; ~20% faster updates on CPU)
