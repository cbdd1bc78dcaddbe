# @package _global_
# Train on a fresh synthetic motion every episode; score on real records never seen in training.
defaults:
  - override /ground_motion: synthetic
name: generalisation
protocol: held_out
# A fresh synthetic motion every chunk: one episode per chunk makes it every episode.
train: {chunk_episodes: 1, checkpoint_every_chunks: 10}
eval:
  every_chunks: 10
  records:
    - ${oc.env:JAXRL_DELAY_RECORDS,../shared/data/records}/RSN879_LANDERS_LCN260.AT2
    - ${oc.env:JAXRL_DELAY_RECORDS,../shared/data/records}/RSN879_LANDERS_LCN345.AT2
    - ${oc.env:JAXRL_DELAY_RECORDS,../shared/data/records}/RSN6_IMPVALL.I_I-ELC180.AT2
