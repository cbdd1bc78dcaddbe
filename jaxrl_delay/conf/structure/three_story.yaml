preset: three_story
