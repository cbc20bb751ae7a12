"""LightningModules: mini-CLIP pretraining, adapter fine-tuning, ARP-DT and its baselines."""
