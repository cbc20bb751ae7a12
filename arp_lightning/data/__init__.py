"""The DataModules: training windows, fine-tuning transitions and multi-view batches read
from the trajectory stores (:mod:`arp_lightning.store`)."""
