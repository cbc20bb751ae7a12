# The paper's random-text ablation: the same reward against an unrelated instruction.
name: random_text
instruction: The weather is sunny and the sky is blue.
