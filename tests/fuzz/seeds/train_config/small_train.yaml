steps: 10
batch_size: 2
